"""The policy input i^t = FE_r(g^t) + FE_r(m^t) + p^t (paper Eq. 1, '+' = concatenation).

One function, ``build_observation``, used by the Gymnasium env and by the policy and trainer
nodes (through ``deployed_policy.ContractObserver``): it takes plain arrays (no simulator
import, so the node runs without it), batched with a leading dimension B, and returns a
float32 (B, ``ObservationLayout.size``) array laid out as

==================  =======  ===========================================================
slice               size     content
==================  =======  ===========================================================
``fpv``             r_g      frozen encoder features of the first-person image g^t
``bev``             r_m      frozen encoder features of the BEV map m^t (each encoder's
                             r is its own: ``EncoderSpec.features``)
``state``           8        p^t: sub-goal x, y in the body frame (m; the point
                             ``lookahead`` m further along the global plan,
                             ``hydro_msgs_py.route.locate``), remaining distance along
                             the plan (m), body velocity v_forward, v_lateral (m/s), yaw
                             rate (rad/s), cos yaw, sin yaw of the body orientation (world)
``pedestrians``     7 k_p    the k_p = ``obs_pedestrians`` nearest perceived pedestrians
                             within ``perception_range``, nearest first, each
                             ``OBJECT_FIELDS``: x, y relative position in the body frame
                             (m), vx, vy velocity relative to the agent in the body frame
                             (m/s; ``perception.track_velocities`` over the decision
                             period), box length, width (m), present (1; a zero-padded
                             row: all 0)
``vehicles``        7 k_v    the same of the k_v = ``obs_vehicles`` nearest perceived
                             vehicles within ``vehicle_range`` (default 30 m: a car at
                             10 m/s is seen 3 s ahead); all zeros without a tracker
``scan``            n_s      a range scan read off the BEV map m^t (``bev_scan``): along
                             n_s = ``obs_scan_rays`` rays from the agent (ray k at yaw
                             2 pi k / n_s in the body frame, 0 forward, counter-clockwise)
                             the distance to the first pixel the robot cannot stand on
                             (``hydro_msgs_py.classes.BEV_FREE_CLASSES``), as a fraction
                             of the map's reach (half its smaller side; 1: nothing within
                             it): the kerbs, buildings and obstacles as a laser scan
                             shows them (what the encoders' features blur)
``progress``        2 or 0   with ``progress_window`` w > 0 s: how far the remaining
                             distance along the plan fell over the last w s (m) and the
                             share of w the stream covers (1 once it is w s long;
                             ``progress_window.ProgressWindow``): the memory the local
                             planner's patience decides on, so a policy cloned from it
                             can tell waiting from having waited long enough
==================  =======  ===========================================================

Velocities are body frame as on ``/odom`` (REP-105 twist in ``base_link``); the simulator's
world-frame velocity converts with ``world_to_body``. Images are validated (shape, dtype,
class ids) with errors naming the expected shape and dtype.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch as th

from hydro_msgs_py.classes import bev_free, validate_labels, within_classes
from hydro_nav_policy.feature_extractor import (
    FrozenEncoder,
    SemanticEncoder,
    default_encoder_path,
    load_encoder,
)

STATE_FIELDS: tuple[str, ...] = (
    'subgoal_x', 'subgoal_y', 'remaining', 'v_forward', 'v_lateral', 'yaw_rate', 'cos_yaw',
    'sin_yaw'
)
STATE_SIZE = len(STATE_FIELDS)
#: one row of the pedestrian and vehicle vectors (module docstring)
OBJECT_FIELDS: tuple[str, ...] = ('x', 'y', 'vx', 'vy', 'length', 'width', 'present')
OBJECT_SIZE = len(OBJECT_FIELDS)
#: the progress part (module docstring), where ``progress_window`` > 0
PROGRESS_FIELDS: tuple[str, ...] = ('progress', 'window_covered')
PROGRESS_SIZE = len(PROGRESS_FIELDS)


@dataclass(frozen=True)
class ObservationLayout:
    """Sizes of the parts of i^t: the ``fpv`` and ``bev`` encoders' features, ``pedestrians``
    and ``vehicles`` object rows, ``scan`` rays, ``progress`` values (0 or ``PROGRESS_SIZE``;
    module docstring)."""

    fpv: int
    bev: int
    pedestrians: int = 6
    vehicles: int = 4
    scan: int = 0
    progress: int = 0

    @property
    def size(self) -> int:
        """Length of the policy input vector, r_g + r_m + 8 + 7 (k_p + k_v) + n_s (+ 2)."""
        return (self.fpv + self.bev + STATE_SIZE
                + OBJECT_SIZE * (self.pedestrians + self.vehicles) + self.scan + self.progress)

    def slices(self) -> dict[str, slice]:
        """Where each part lies in the vector."""
        r = self.fpv + self.bev
        s = r + STATE_SIZE
        p = s + OBJECT_SIZE * self.pedestrians
        v = p + OBJECT_SIZE * self.vehicles
        return {'fpv': slice(0, self.fpv), 'bev': slice(self.fpv, r), 'state': slice(r, s),
                'pedestrians': slice(s, p), 'vehicles': slice(p, v),
                'scan': slice(v, v + self.scan), 'progress': slice(v + self.scan, self.size)}


@dataclass(frozen=True)
class SensorEncoders:
    """The two frozen encoders FE_r: first-person image and BEV map (set to eval, no grad)."""

    fpv: SemanticEncoder | FrozenEncoder
    bev: SemanticEncoder | FrozenEncoder

    def __post_init__(self) -> None:
        for enc in (self.fpv, self.bev):  # frozen: running batch-norm statistics, no grad
            enc.eval()
            enc.requires_grad_(False)

    def frozen(self) -> SensorEncoders:
        """The pair in inference-only form (``FrozenEncoder``: the same outputs to float
        rounding, in fewer operations), as the env and the policy node run them."""
        return SensorEncoders(*(e if isinstance(e, FrozenEncoder) else FrozenEncoder(e)
                                for e in (self.fpv, self.bev)))  # fmt: skip

    def layout(self, pedestrians: int, vehicles: int, scan: int = 0,
               progress_window: float = 0.0) -> ObservationLayout:
        """The observation layout of these encoders with that many object rows and rays,
        and the progress part where ``progress_window`` > 0."""
        return ObservationLayout(self.fpv.spec.features, self.bev.spec.features, pedestrians,
                                 vehicles, scan,
                                 PROGRESS_SIZE if progress_window > 0 else 0)


def load_sensor_encoders(
    fpv_path: str | Path | None = None,
    bev_path: str | Path | None = None,
    fpv_shape: tuple[int, int] | None = None,
    bev_shape: tuple[int, int] | None = None,
) -> SensorEncoders:
    """Load both encoders (default: the shipped ``models/encoder_{fpv,bev}.pt``), checking
    the image shapes when given (e.g. from the sensors config)."""
    return SensorEncoders(
        fpv=load_encoder(fpv_path or default_encoder_path('fpv'), 'fpv', fpv_shape),
        bev=load_encoder(bev_path or default_encoder_path('bev'), 'bev', bev_shape),
    )


def world_to_body(vectors: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(B, 2) world-frame vectors expressed in the body frame of headings ``yaw`` (B,)."""
    v = np.asarray(vectors, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], axis=1)


def _images(images: np.ndarray, encoder: SemanticEncoder, name: str) -> np.ndarray:
    spec = encoder.spec
    expected = f'(B, {spec.height}, {spec.width}) uint8 class ids'
    if not isinstance(images, np.ndarray):
        raise TypeError(f'{name}: expected a numpy array {expected}, got {type(images).__name__}')
    if images.ndim != 3 or images.shape[1:] != (spec.height, spec.width):
        raise ValueError(f'{name}: expected shape {expected}, got {images.shape}')
    if images.dtype != np.uint8:
        raise ValueError(f'{name}: expected dtype {expected}, got {images.dtype}')
    return validate_labels(images, name)


def _state_array(value: np.ndarray, batch: int, width: int | None, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    shape = (batch,) if width is None else (batch, width)
    if arr.shape != shape:
        raise ValueError(f'{name}: expected shape {shape} (batch {batch}), got {arr.shape}')
    if not np.isfinite(arr).all():
        raise ValueError(f'{name}: non-finite values')
    return arr


def agent_state_vector(
    position: np.ndarray,
    yaw: np.ndarray,
    velocity_body: np.ndarray,
    yaw_rate: np.ndarray,
    subgoal: np.ndarray,
    remaining: np.ndarray,
) -> np.ndarray:
    """p^t (B, 8) float32, ``STATE_FIELDS``; inputs (B, 2), (B,), (B, 2), (B,), world
    sub-goal (B, 2), remaining distance along the plan (B,)."""
    pos = np.asarray(position, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f'position: expected shape (B, 2), got {pos.shape}')
    b = pos.shape[0]
    yaw = _state_array(yaw, b, None, 'yaw')
    vel = _state_array(velocity_body, b, 2, 'velocity_body')
    rate = _state_array(yaw_rate, b, None, 'yaw_rate')
    rest = _state_array(remaining, b, None, 'remaining')
    if (rest < 0).any():
        raise ValueError('remaining: must be >= 0 m')
    out = np.empty((b, STATE_SIZE), dtype=np.float32)
    out[:, 0:2] = world_to_body(_state_array(subgoal, b, 2, 'subgoal') - pos, yaw)
    out[:, 2] = rest
    out[:, 3:5] = vel
    out[:, 5] = rate
    out[:, 6] = np.cos(yaw)
    out[:, 7] = np.sin(yaw)
    return out


def object_vectors(
    position: np.ndarray,
    yaw: float,
    velocity_body: np.ndarray,
    objects: np.ndarray,
    velocities: np.ndarray,
    boxes: np.ndarray,
    k: int,
    max_range: float,
) -> np.ndarray:
    """(k * 7,) float32 rows ``OBJECT_FIELDS`` of the k nearest of N objects within
    ``max_range`` of one agent, nearest first, zero-padded: agent world position (2,),
    heading, body velocity (2,); object world positions (N, 2), world velocities (N, 2),
    boxes (N, >= 2) (length, width, ...)."""
    out = np.zeros((k, OBJECT_SIZE), dtype=np.float32)
    if k == 0:
        return out.reshape(-1)
    pos = _state_array(np.reshape(position, (1, -1)), 1, 2, 'position')
    v_agent = _state_array(np.reshape(velocity_body, (1, -1)), 1, 2, 'velocity_body')
    yaw = float(_state_array(np.reshape(yaw, (1,)), 1, None, 'yaw')[0])
    objects = np.asarray(objects, dtype=np.float64).reshape(-1, 2)
    n = len(objects)
    vel = _state_array(np.asarray(velocities, dtype=np.float64).reshape(-1, 2), n, 2,
                       'object velocities')
    boxes = np.asarray(boxes, dtype=np.float64)
    if boxes.ndim != 2 or boxes.shape[0] != n or boxes.shape[1] < 2:
        raise ValueError(f'object boxes: expected shape ({n}, >= 2), got {boxes.shape}')
    yaws = np.full(n, yaw)
    rel = world_to_body(_state_array(objects, n, 2, 'object positions') - pos, yaws)
    dist = np.hypot(rel[:, 0], rel[:, 1])
    near = np.flatnonzero(dist <= max_range)
    near = near[np.argsort(dist[near], kind='stable')][:k]
    m = len(near)
    out[:m, 0:2] = rel[near]
    out[:m, 2:4] = world_to_body(vel[near], yaws[near]) - v_agent
    out[:m, 4:6] = boxes[near, :2]
    out[:m, 6] = 1.0
    return out.reshape(-1)


@functools.lru_cache(maxsize=8)
def _scan_samples(height: int, width: int, rays: int) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """Pixel rows and columns (rays, S) of the samples along each ray, every half pixel
    from the centre out to the reach, and their distances as a fraction of the reach (S,)
    (``core/bev.py``'s placement: row i's centre lies (H/2 - i - 1/2) px ahead, column j's
    (W/2 - j - 1/2) px to the left)."""
    reach = 0.5 * min(height, width)
    radii = np.arange(0.5, reach, 0.5)
    yaw = 2.0 * np.pi * np.arange(rays) / rays
    ahead, left = radii[None] * np.cos(yaw)[:, None], radii[None] * np.sin(yaw)[:, None]
    rows = np.clip(np.floor(0.5 * height - ahead), 0, height - 1).astype(np.intp)
    cols = np.clip(np.floor(0.5 * width - left), 0, width - 1).astype(np.intp)
    return rows, cols, radii / reach


def bev_scan(labels: np.ndarray, rays: int) -> np.ndarray:
    """(B, rays) float32 range scan of BEV maps (B, H, W) of class ids (module docstring,
    ``scan``): per ray the distance to its first blocked sample as a fraction of the map's
    reach, 1 where the ray stays free out to the reach."""
    b, height, width = labels.shape
    if rays == 0:
        return np.zeros((b, 0), np.float32)
    rows, cols, fraction = _scan_samples(height, width, rays)
    blocked = ~bev_free(labels[:, rows, cols])  # (B, rays, S)
    first = blocked.argmax(axis=2)
    return np.where(blocked.any(axis=2), fraction[first], 1.0).astype(np.float32)


def build_observation(
    encoders: SensorEncoders,
    fpv: np.ndarray,
    bev: np.ndarray,
    position: np.ndarray,
    yaw: np.ndarray,
    velocity_body: np.ndarray,
    yaw_rate: np.ndarray,
    subgoal: np.ndarray,
    remaining: np.ndarray,
    objects: np.ndarray | None = None,
    scan_rays: int = 0,
    progress: np.ndarray | None = None,
) -> np.ndarray:
    """i^t (B, size) float32 of B agents: images (B, H, W) uint8, world position (B, 2),
    yaw (B,), body velocity (B, 2), yaw rate (B,), world sub-goal (B, 2), remaining
    distance along the plan (B,), the pedestrian and vehicle rows (B, 7 (k_p + k_v))
    of ``object_vectors`` (None: no object rows), ``scan_rays`` rays of ``bev_scan`` and the
    progress part (B, 2) (``ProgressWindow.update``; None: none)."""
    fpv = _images(fpv, encoders.fpv, 'fpv image')
    bev = _images(bev, encoders.bev, 'bev image')
    if fpv.shape[0] != bev.shape[0]:
        raise ValueError(f'batch sizes differ: fpv {fpv.shape[0]}, bev {bev.shape[0]}')
    state = agent_state_vector(position, yaw, velocity_body, yaw_rate, subgoal, remaining)
    if state.shape[0] != fpv.shape[0]:
        raise ValueError(f'batch sizes differ: images {fpv.shape[0]}, state {state.shape[0]}')
    rows = np.zeros((state.shape[0], 0), np.float32) if objects is None else \
        np.asarray(objects, dtype=np.float32)
    if rows.ndim != 2 or rows.shape[0] != state.shape[0] or rows.shape[1] % OBJECT_SIZE:
        raise ValueError(f'objects: expected shape (B={state.shape[0]}, 7 n), got {rows.shape}')
    if not np.isfinite(rows).all():
        raise ValueError('objects: non-finite values')
    extra = np.zeros((state.shape[0], 0), np.float32) if progress is None else \
        np.asarray(progress, dtype=np.float32)
    if extra.ndim != 2 or extra.shape[0] != state.shape[0] or extra.shape[1] not in (
            0, PROGRESS_SIZE) or not np.isfinite(extra).all():
        raise ValueError(f'progress: expected finite values of shape (B={state.shape[0]}, '
                         f'{PROGRESS_SIZE}), got {extra.shape}')
    with th.inference_mode():
        f, m = (encoder(th.from_numpy(np.ascontiguousarray(
            within_classes(images, encoder.spec.num_classes)))).numpy()
            for encoder, images in ((encoders.fpv, fpv), (encoders.bev, bev)))
    return np.concatenate([f, m, state, rows, bev_scan(bev, scan_rays), extra], axis=1,
                          dtype=np.float32)
