"""Validated, frozen configuration of the semantic sensors (``config/sensors.yaml``).

Three sections: ``camera`` (the first-person camera, ``camera.py``), ``bev`` (the BEV map,
``bev.py``) and ``prisms`` (heights of the label map's static classes, extruded as prisms:
the world files give footprints only). Every key is required; a bad value fails at load with
a message naming the file, the key and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from hydro_msgs_py.classes import CLASS_ID
from hydro_msgs_py.params import bounded, check_ranges, config_dir, load_params


def _check_ints(obj: object, where: str, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'{where}{name}: expected an integer, got {value!r}')


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole camera on the agent's head (``camera.py`` explains the pitch model)."""

    width: int = bounded(64, 8, 1024)  # px
    height: int = bounded(64, 8, 1024)  # px
    hfov_deg: float = bounded(90.0, 10.0, 170.0)  # horizontal field of view
    eye_height: float = bounded(1.5, 0.1, 3.0)  # m above the ground
    pitch_deg: float = bounded(10.0, -45.0, 45.0)  # downward tilt of the optical axis
    max_range: float = bounded(30.0, 1.0, 200.0)  # m
    near: float = bounded(0.05, 0.001, 1.0)  # m

    def __post_init__(self) -> None:
        _check_ints(self, 'camera.', ('width', 'height'))
        check_ranges(self, 'camera.')
        if self.near >= self.max_range:
            raise ValueError(f'camera.near ({self.near}) must be < camera.max_range '
                             f'({self.max_range})')  # fmt: skip

    @property
    def focal(self) -> float:
        """Focal length in pixels (square pixels): f = (W / 2) / tan(hfov / 2)."""
        return 0.5 * self.width / math.tan(math.radians(0.5 * self.hfov_deg))

    @property
    def horizon_row(self) -> float:
        """Image row (continuous, 0 = top edge) of the horizon: H / 2 - f tan(pitch)."""
        return 0.5 * self.height - self.focal * math.tan(math.radians(self.pitch_deg))


@dataclass(frozen=True)
class BevConfig:
    """Agent-centred, agent-aligned BEV map: image up = forward, image left = left."""

    width: int = bounded(64, 8, 1024)  # px
    height: int = bounded(64, 8, 1024)  # px
    resolution: float = bounded(0.125, 0.01, 2.0)  # m per px
    goal_radius_px: float = bounded(1.5, 0.5, 16.0)
    draw_agent: bool = True

    def __post_init__(self) -> None:
        _check_ints(self, 'bev.', ('width', 'height'))
        check_ranges(self, 'bev.')


@dataclass(frozen=True)
class PrismHeights:
    """Heights (m) of the static classes of the label map, extruded as vertical prisms."""

    building_height: float = bounded(8.0, 0.1, 100.0)
    obstacle_height: float = bounded(1.0, 0.05, 20.0)
    vegetation_height: float = bounded(1.2, 0.05, 30.0)

    def __post_init__(self) -> None:
        check_ranges(self, 'prisms.')

    def by_class(self) -> dict[int, float]:
        """{class id: height} of the extruded static classes."""
        return {
            CLASS_ID['building']: self.building_height,
            CLASS_ID['obstacle']: self.obstacle_height,
            CLASS_ID['vegetation']: self.vegetation_height,
        }


@dataclass(frozen=True)
class SensorsConfig:
    """The three sections of ``config/sensors.yaml``."""

    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    bev: BevConfig = dataclasses.field(default_factory=BevConfig)
    prisms: PrismHeights = dataclasses.field(default_factory=PrismHeights)

    @classmethod
    def load(cls, path: str | Path | None = None) -> SensorsConfig:
        """Load every section from YAML (default ``config/sensors.yaml``)."""
        path = Path(path) if path is not None else config_dir() / 'sensors.yaml'
        try:
            return cls(
                camera=load_params(CameraConfig, path, 'camera'),
                bev=load_params(BevConfig, path, 'bev'),
                prisms=load_params(PrismHeights, path, 'prisms'),
            )
        except ValueError as exc:
            msg = str(exc)
            raise ValueError(msg if msg.startswith(path.name) else f'{path.name}: {msg}') from None
