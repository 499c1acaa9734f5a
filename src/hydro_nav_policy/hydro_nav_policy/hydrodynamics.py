"""Hydrodynamic velocity prediction (paper Sec. III-B, Eq. 3-10), numpy, batched.

All arrays are batched over arbitrary leading dimensions. Boxes are (b_x depth, b_y width,
b_z height) in metres; velocities are body-frame (x forward, y left, z up, REP-103).

Two readings of the "fluid element" (DESIGN.md, "The paper in code"):

- ``"agent"``: the agent's own box at t and t+dt, its own velocity and yaw rate (literal Eq. 10).
- ``"crowd"``: translation, strain rate and vorticity of the perceived pedestrians' velocity
  field around the agent, estimated SPH-style with a compact kernel (kernel-weighted mean and
  a kernel-corrected velocity gradient); dr is still the agent's own box (Eq. 4).

Both use only what a robot perceives in its last two frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

TERMS: tuple[str, ...] = ("trans", "deform", "rotate")
ROTATE_SIGNS: tuple[str, ...] = ("cross", "paper")
STRATEGIES: tuple[str, ...] = ("agent", "crowd")


def _finite(name: str, x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if not np.isfinite(x).all():
        raise ValueError(f"{name} contains non-finite values")
    return x


def _check_box(name: str, b: np.ndarray) -> np.ndarray:
    b = _finite(name, b)
    if b.shape[-1:] != (3,):
        raise ValueError(f"{name} must have a last dimension of 3 (b_x, b_y, b_z), got {b.shape}")
    if np.any(b <= 0.0):
        raise ValueError(f"{name} has zero or negative extents; boxes must be > 0")
    return b


def _check_dt(dt: np.ndarray | float) -> np.ndarray:
    dt = _finite("dt", dt)
    if np.any(dt <= 0.0):
        raise ValueError("dt must be > 0")
    return dt


def _check_rotate_sign(rotate_sign: str) -> None:
    if rotate_sign not in ROTATE_SIGNS:
        raise ValueError(f"rotate_sign must be one of {ROTATE_SIGNS}, got {rotate_sign!r}")


def half_extent_displacement(b: np.ndarray, b_next: np.ndarray) -> np.ndarray:
    """dr = (b' + b) / 2 (Eq. 4), shape (..., 3)."""
    return 0.5 * (_check_box("b_next", b_next) + _check_box("b", b))


def deformation_tensor(b: np.ndarray, b_next: np.ndarray, dt: np.ndarray | float) -> np.ndarray:
    """E (..., 3, 3) exactly as printed in Eq. 9 (e_xx Eq. 7, e_xy Eq. 8, lower-left -e_xy)."""
    b = _check_box("b", b)
    b_next = _check_box("b_next", b_next)
    dt = _check_dt(dt)
    diff = b_next - b
    summ = b_next + b
    e_xx = 2.0 * diff[..., 0] / (dt * summ[..., 0])
    e_yy = 2.0 * diff[..., 1] / (dt * summ[..., 1])
    e_xy = (diff[..., 0] / summ[..., 1] + diff[..., 1] / summ[..., 0]) / dt
    e = np.zeros((*e_xx.shape, 3, 3))
    e[..., 0, 0] = e_xx
    e[..., 0, 1] = e_xy
    e[..., 1, 0] = -e_xy
    e[..., 1, 1] = e_yy
    return e


def rotation_velocity(
    omega_z: np.ndarray, dr: np.ndarray, rotate_sign: str = "cross"
) -> np.ndarray:
    """v_Rotate = omega x dr with omega = (0, 0, omega_z) (Eq. 3).

    ``"cross"`` is the true cross product (-w dy, w dx, 0); ``"paper"`` is Eq. 10 as printed
    (+w dy, w dx, 0).
    """
    _check_rotate_sign(rotate_sign)
    omega_z = np.asarray(omega_z, dtype=np.float64)
    sign_x = -1.0 if rotate_sign == "cross" else 1.0
    out = np.zeros(np.broadcast_shapes((*omega_z.shape, 3), dr.shape))
    out[..., 0] = sign_x * omega_z * dr[..., 1]
    out[..., 1] = omega_z * dr[..., 0]
    return out


def velocity_terms(
    b: np.ndarray,
    b_next: np.ndarray,
    v: np.ndarray,
    omega_z: np.ndarray | float,
    dt: np.ndarray | float,
    rotate_sign: str = "cross",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(v_Trans, v_Deform, v_Rotate), each (..., 3): Eq. 3 with dr (Eq. 4) and E (Eq. 9).

    v_Deform = E . dr equals the closed form printed in Eq. 10.
    """
    _check_rotate_sign(rotate_sign)
    v = _finite("v", v)
    if v.shape[-1:] != (3,):
        raise ValueError(f"v must have a last dimension of 3, got {v.shape}")
    omega_z = _finite("omega_z", omega_z)
    dr = half_extent_displacement(b, b_next)
    e = deformation_tensor(b, b_next, dt)
    v_deform = np.einsum("...ij,...j->...i", e, dr)
    v_rotate = rotation_velocity(omega_z, dr, rotate_sign)
    shape = np.broadcast_shapes(v.shape, v_deform.shape, v_rotate.shape)
    return (
        np.broadcast_to(v, shape).copy(),
        np.broadcast_to(v_deform, shape).copy(),
        np.broadcast_to(v_rotate, shape).copy(),
    )


def combine_terms(
    v_trans: np.ndarray,
    v_deform: np.ndarray,
    v_rotate: np.ndarray,
    terms: Sequence[str] = TERMS,
) -> np.ndarray:
    """Sum of the selected Helmholtz terms (Eq. 10, first line; Table II ablation)."""
    unknown = set(terms) - set(TERMS)
    if unknown:
        raise ValueError(f"terms must be a subset of {TERMS}, got {sorted(unknown)}")
    parts = {"trans": v_trans, "deform": v_deform, "rotate": v_rotate}
    out = np.zeros_like(v_trans)
    for name in terms:
        out = out + parts[name]
    return out


def predict_velocity(
    b: np.ndarray,
    b_next: np.ndarray,
    v: np.ndarray,
    omega_z: np.ndarray | float,
    dt: np.ndarray | float,
    terms: Sequence[str] = TERMS,
    rotate_sign: str = "cross",
) -> np.ndarray:
    """v^(t+dt) = v_Trans + v_Deform + v_Rotate (Eq. 10), restricted to ``terms``."""
    return combine_terms(*velocity_terms(b, b_next, v, omega_z, dt, rotate_sign), terms=terms)


def velocities_from_positions(
    p_prev: np.ndarray, p_now: np.ndarray, dt: np.ndarray | float
) -> np.ndarray:
    """Finite-difference velocity (p_now - p_prev) / dt for positions in one common frame."""
    dt = _check_dt(dt)
    return (_finite("p_now", p_now) - _finite("p_prev", p_prev)) / np.asarray(dt)[..., None, None]


def sph_kernel(r: np.ndarray, h: float) -> np.ndarray:
    """2-D poly6 SPH kernel W(r, h) = 4 / (pi h^8) (h^2 - r^2)^3 for r < h, else 0."""
    q = np.clip(h * h - r * r, 0.0, None)
    return 4.0 / (np.pi * h**8) * q**3


def crowd_flow(
    ped_position: np.ndarray,
    ped_velocity: np.ndarray,
    ped_box: np.ndarray,
    mask: np.ndarray,
    agent_velocity: np.ndarray,
    agent_box: np.ndarray,
    smoothing_length: float,
    ridge: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """Kernel-weighted velocity v0 (..., 2) and velocity gradient G (..., 2, 2) at the agent.

    The agent is a particle at the origin with its own velocity; pedestrians j are particles
    at ``ped_position`` (body frame, relative to the agent) with mass = footprint b_x b_y.
    v0 = sum_j m_j W_j v_j / sum_j m_j W_j (Shepard-normalised SPH average) and
    G = B (M + ridge h^2 sum_j m_j W_j I)^-1 with B = sum_j m_j W_j (v_j - v0) r_j^T and
    M = sum_j m_j W_j r_j r_j^T (kernel-corrected SPH gradient, a weighted least-squares fit);
    the ridge makes G fall smoothly to 0 when too few pedestrians are near.
    G[i, k] = d v_i / d x_k.
    """
    if smoothing_length <= 0.0:
        raise ValueError("smoothing_length must be > 0")
    mask = np.asarray(mask, dtype=bool)
    # Padding rows (mask False) may hold anything, NaN included: they get zero weight.
    pos = _finite("ped_position", np.where(mask[..., None], ped_position, 0.0))
    vel = _finite("ped_velocity", np.where(mask[..., None], ped_velocity, 0.0))
    box = np.where(mask[..., None], np.asarray(ped_box, dtype=np.float64), 1.0)
    _check_box("ped_box", box)
    agent_box = _check_box("agent_box", agent_box)
    agent_v = _finite("agent_velocity", agent_velocity)[..., :2]
    h = smoothing_length
    w = sph_kernel(np.linalg.norm(pos, axis=-1), h) * box[..., 0] * box[..., 1] * mask
    w_self = sph_kernel(np.zeros(()), h) * agent_box[..., 0] * agent_box[..., 1]
    w_sum = w_self + w.sum(axis=-1)
    v0 = (w_self[..., None] * agent_v + np.einsum("...j,...jk->...k", w, vel)) / w_sum[..., None]
    dv = vel - v0[..., None, :]
    b_mat = np.einsum("...j,...ji,...jk->...ik", w, dv, pos)
    m_mat = np.einsum("...j,...ji,...jk->...ik", w, pos, pos)
    m_mat = m_mat + (ridge * h * h * w_sum)[..., None, None] * np.eye(2)
    grad = b_mat @ np.linalg.inv(m_mat)
    return v0, grad


def crowd_velocity_terms(
    agent_box: np.ndarray,
    agent_box_next: np.ndarray,
    agent_velocity: np.ndarray,
    ped_position: np.ndarray,
    ped_velocity: np.ndarray,
    ped_box: np.ndarray,
    mask: np.ndarray,
    smoothing_length: float = 2.0,
    rotate_sign: str = "cross",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(v_Trans, v_Deform, v_Rotate) of the crowd flow around the agent (Eq. 3 on a flow field).

    v_Trans = (v0, v_z of the agent); E = the strain rate (G + G^T)/2 and omega_z =
    (dv_y/dx - dv_x/dy)/2 (the definitions under Eq. 5) of the kernel-estimated field;
    dr from the agent's own box (Eq. 4).
    """
    _check_rotate_sign(rotate_sign)
    dr = half_extent_displacement(agent_box, agent_box_next)
    v0, grad = crowd_flow(
        ped_position, ped_velocity, ped_box, mask, agent_velocity, agent_box_next,
        smoothing_length,
    )
    strain = 0.5 * (grad + np.swapaxes(grad, -1, -2))
    omega_z = 0.5 * (grad[..., 1, 0] - grad[..., 0, 1])
    v_trans = np.concatenate([v0, np.asarray(agent_velocity, dtype=np.float64)[..., 2:3]], -1)
    v_deform = np.zeros_like(v_trans)
    v_deform[..., :2] = np.einsum("...ij,...j->...i", strain, dr[..., :2])
    v_rotate = rotation_velocity(omega_z, dr, rotate_sign)
    return v_trans, v_deform, v_rotate


@dataclass(frozen=True)
class Perception:
    """What the robot perceives over its last two frames (body frame of the agent at t).

    ``agent_box_prev``/``agent_box`` are b and b' of Eq. 4; pedestrians' positions are relative
    to the agent, velocities are their ground velocities rotated into the agent's body frame,
    ``ped_rel_yaw`` their body yaw minus the agent's body yaw; ``ped_mask`` marks valid rows.
    """

    agent_box_prev: np.ndarray  # (3,)
    agent_box: np.ndarray  # (3,)
    agent_velocity: np.ndarray  # (3,)
    agent_yaw_rate: float
    dt: float
    ped_position: np.ndarray  # (N, 2)
    ped_velocity: np.ndarray  # (N, 2)
    ped_box: np.ndarray  # (N, 3)
    ped_rel_yaw: np.ndarray  # (N,)
    ped_mask: np.ndarray  # (N,) bool


def fluid_element_terms(
    perception: Perception,
    strategy: str = "agent",
    rotate_sign: str = "cross",
    smoothing_length: float = 2.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(v_Trans, v_Deform, v_Rotate) for the chosen fluid element, ``"agent"`` or ``"crowd"``."""
    p = perception
    if strategy == "agent":
        return velocity_terms(
            p.agent_box_prev, p.agent_box, p.agent_velocity, p.agent_yaw_rate, p.dt, rotate_sign
        )
    if strategy == "crowd":
        _check_dt(p.dt)
        return crowd_velocity_terms(
            p.agent_box_prev, p.agent_box, p.agent_velocity, p.ped_position, p.ped_velocity,
            p.ped_box, p.ped_mask, smoothing_length, rotate_sign,
        )
    raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
