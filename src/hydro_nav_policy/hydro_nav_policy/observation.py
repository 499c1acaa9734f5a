"""The policy input i^t = FE_r(g^t) + FE_r(m^t) + p^t (paper Eq. 1, '+' = concatenation).

One function, ``build_observation``, used by the Gymnasium env and by the policy node: it
takes plain arrays (no simulator import, so the node runs without it), batched with a
leading dimension B, and returns a float32 (B, 2 r + 8) array laid out as

==============  ======  ===========================================================
slice           size    content
==============  ======  ===========================================================
``fpv``         r       frozen encoder features of the first-person image g^t
``bev``         r       frozen encoder features of the BEV map m^t
``state``       8       p^t: goal x, y in the body frame (m), goal distance (m),
                        body velocity v_forward, v_lateral (m/s), yaw rate (rad/s),
                        cos yaw, sin yaw of the body orientation (world frame)
==============  ======  ===========================================================

Velocities are body frame as on ``/odom`` (REP-105 twist in ``base_link``); the simulator's
world-frame velocity converts with ``world_to_body``. Images are validated (shape, dtype,
class ids) with errors naming the expected shape and dtype.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch as th

from hydro_msgs_py.classes import validate_labels
from hydro_nav_policy.feature_extractor import (
    FrozenEncoder,
    SemanticEncoder,
    default_encoder_path,
    load_encoder,
)

STATE_FIELDS: tuple[str, ...] = (
    'goal_x', 'goal_y', 'goal_distance', 'v_forward', 'v_lateral', 'yaw_rate', 'cos_yaw', 'sin_yaw'
)
STATE_SIZE = len(STATE_FIELDS)


@dataclass(frozen=True)
class SensorEncoders:
    """The two frozen encoders FE_r: first-person image and BEV map (set to eval, no grad)."""

    fpv: SemanticEncoder | FrozenEncoder
    bev: SemanticEncoder | FrozenEncoder

    @property
    def features(self) -> int:
        """r of each encoder (they must agree)."""
        return self.fpv.spec.features

    @property
    def size(self) -> int:
        """Length of the policy input vector, 2 r + 8."""
        return self.fpv.spec.features + self.bev.spec.features + STATE_SIZE

    def __post_init__(self) -> None:
        if self.fpv.spec.features != self.bev.spec.features:
            raise ValueError(f'encoders disagree on r: fpv {self.fpv.spec.features}, '
                             f'bev {self.bev.spec.features}')  # fmt: skip
        for enc in (self.fpv, self.bev):  # frozen: running batch-norm statistics, no grad
            enc.eval()
            enc.requires_grad_(False)

    def frozen(self) -> SensorEncoders:
        """The pair in inference-only form (``FrozenEncoder``: the same outputs to float
        rounding, in fewer operations), as the env and the policy node run them."""
        return SensorEncoders(*(e if isinstance(e, FrozenEncoder) else FrozenEncoder(e)
                                for e in (self.fpv, self.bev)))  # fmt: skip

    def slices(self) -> dict[str, slice]:
        """Where each part lies in the vector."""
        r = self.features
        return {'fpv': slice(0, r), 'bev': slice(r, 2 * r), 'state': slice(2 * r, self.size)}


def load_sensor_encoders(
    fpv_path: str | Path | None = None,
    bev_path: str | Path | None = None,
    fpv_shape: tuple[int, int] | None = None,
    bev_shape: tuple[int, int] | None = None,
    features: int | None = None,
) -> SensorEncoders:
    """Load both encoders (default: the shipped ``models/encoder_{fpv,bev}.pt``), checking
    the image shapes and r when given (e.g. from the sensors config)."""
    return SensorEncoders(
        fpv=load_encoder(fpv_path or default_encoder_path('fpv'), 'fpv', fpv_shape, features),
        bev=load_encoder(bev_path or default_encoder_path('bev'), 'bev', bev_shape, features),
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
    goal: np.ndarray,
) -> np.ndarray:
    """p^t (B, 8) float32, ``STATE_FIELDS``; inputs (B, 2), (B,), (B, 2), (B,), (B, 2)."""
    pos = np.asarray(position, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f'position: expected shape (B, 2), got {pos.shape}')
    b = pos.shape[0]
    yaw = _state_array(yaw, b, None, 'yaw')
    vel = _state_array(velocity_body, b, 2, 'velocity_body')
    rate = _state_array(yaw_rate, b, None, 'yaw_rate')
    goal_b = world_to_body(_state_array(goal, b, 2, 'goal') - pos, yaw)
    out = np.empty((b, STATE_SIZE), dtype=np.float32)
    out[:, 0:2] = goal_b
    out[:, 2] = np.hypot(goal_b[:, 0], goal_b[:, 1])
    out[:, 3:5] = vel
    out[:, 5] = rate
    out[:, 6] = np.cos(yaw)
    out[:, 7] = np.sin(yaw)
    return out


def build_observation(
    encoders: SensorEncoders,
    fpv: np.ndarray,
    bev: np.ndarray,
    position: np.ndarray,
    yaw: np.ndarray,
    velocity_body: np.ndarray,
    yaw_rate: np.ndarray,
    goal: np.ndarray,
) -> np.ndarray:
    """i^t (B, 2 r + 8) float32 of B agents: images (B, H, W) uint8, world position (B, 2),
    yaw (B,), body velocity (B, 2), yaw rate (B,), world goal (B, 2)."""
    fpv = _images(fpv, encoders.fpv, 'fpv image')
    bev = _images(bev, encoders.bev, 'bev image')
    if fpv.shape[0] != bev.shape[0]:
        raise ValueError(f'batch sizes differ: fpv {fpv.shape[0]}, bev {bev.shape[0]}')
    state = agent_state_vector(position, yaw, velocity_body, yaw_rate, goal)
    if state.shape[0] != fpv.shape[0]:
        raise ValueError(f'batch sizes differ: images {fpv.shape[0]}, state {state.shape[0]}')
    with th.inference_mode():
        f = encoders.fpv(th.from_numpy(np.ascontiguousarray(fpv))).numpy()
        m = encoders.bev(th.from_numpy(np.ascontiguousarray(bev))).numpy()
    return np.concatenate([f, m, state], axis=1, dtype=np.float32)
