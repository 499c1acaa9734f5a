"""The "hydro" observation key: the regularizer's per-step inputs, hidden from the network.

The key is a flat float32 vector carried by every rollout and replay buffer unchanged:

=======================  ====  =========================================================
slice                    size  content
=======================  ====  =========================================================
``terms``                9     v_Trans, v_Deform, v_Rotate (3 each, body frame, Eq. 10)
``dt``                   1     the agent's step dt, s
``phasor("inverse")``    2     (R, phi) of sum_i w_i sin(rel_yaw_i - theta), w_i = 1/d_i
``phasor("centrality")`` 2     the same with w_i = c_i / d_i
``rel_yaw``              K     pedestrian body yaw minus the agent's body yaw, rad
``distance``             K     distance agent - pedestrian d_i, m (1.0 where invalid)
``mask``                 K     1 for a perceived pedestrian, 0 for padding
``centrality``           K     eigenvector centrality c_i of the pedestrian (see below)
``w_inverse``            K     Eq. 13 weight mask / max(d_i, 0.1 m)
``w_centrality``         K     weight c_i mask / max(d_i, 0.1 m) (the centrality option)
=======================  ====  =========================================================

The three Helmholtz terms are stored separately (not only their sum v_hat) so that Table II's
ablation is a training switch of ``HydroRegConfig``. With o_a the orientation after the
commanded yaw rate (theta = yaw_rate * dt), o_a x o_i = sin(rel_yaw_i - theta): frame
invariant. Everything that needs no gradient is precomputed here so that the regularizer costs
few tensor operations per update: the weights (the floor of 0.1 m keeps overlapping bodies
finite and the all-zero padding of recurrent batches at weight 0) and the phasor
sum_i w_i sin(rel_yaw_i - theta) = R sin(phi - theta), R = hypot(S, C), phi = atan2(S, C),
S = sum_i w_i sin(rel_yaw_i), C = sum_i w_i cos(rel_yaw_i), which turns the signed sum of
Eq. 13 into one sine per sample.
Centrality: principal eigenvector of the weighted adjacency of the agent and its K nearest
pedestrians (complete graph, edge weight 1 / max(d, 0.1 m)), scaled to a maximum of 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from stable_baselines3.common.torch_layers import CombinedExtractor

from hydro_nav_policy.hydrodynamics import Perception, fluid_element_terms

HYDRO_KEY = "hydro"
MIN_GRAPH_DISTANCE = 0.1  # m, floor of d in the graph and in the Eq. 13 weights


@dataclass(frozen=True)
class HydroObsLayout:
    """Slices of the "hydro" vector for K pedestrians."""

    k: int = 8

    def __post_init__(self) -> None:
        if not isinstance(self.k, int) or not 1 <= self.k <= 256:
            raise ValueError(f"k (pedestrians in the hydro key) must be in [1, 256], got {self.k}")

    @property
    def size(self) -> int:
        """Length of the vector, 14 + 6 K."""
        return 14 + 6 * self.k

    @property
    def terms(self) -> slice:
        return slice(0, 9)

    @property
    def dt(self) -> int:
        return 9

    def phasor(self, weights: str) -> tuple[int, int]:
        """Indices (R, phi) of the phasor for ``weights`` "inverse" or "centrality"."""
        offset = {"inverse": 10, "centrality": 12}[weights]
        return offset, offset + 1

    def _ped(self, i: int) -> slice:
        return slice(14 + i * self.k, 14 + (i + 1) * self.k)

    @property
    def rel_yaw(self) -> slice:
        return self._ped(0)

    @property
    def distance(self) -> slice:
        return self._ped(1)

    @property
    def mask(self) -> slice:
        return self._ped(2)

    @property
    def centrality(self) -> slice:
        return self._ped(3)

    @property
    def w_inverse(self) -> slice:
        return self._ped(4)

    @property
    def w_centrality(self) -> slice:
        return self._ped(5)

    def space(self) -> gym.spaces.Box:
        """The gymnasium space of the key."""
        return gym.spaces.Box(-np.inf, np.inf, shape=(self.size,), dtype=np.float32)


def eigenvector_centrality(positions: np.ndarray) -> np.ndarray:
    """Centrality (n+1,) of the agent (row 0, at the origin) and n pedestrians at ``positions``."""
    nodes = np.concatenate([np.zeros((1, 2)), np.asarray(positions, dtype=np.float64)], 0)
    d = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    adj = 1.0 / np.maximum(d, MIN_GRAPH_DISTANCE)
    np.fill_diagonal(adj, 0.0)
    if len(nodes) == 1:
        return np.ones(1)
    _, vecs = np.linalg.eigh(adj)
    c = np.abs(vecs[:, -1])
    return c / c.max()


def build_hydro_obs(
    perception: Perception,
    layout: HydroObsLayout,
    strategy: str = "agent",
    rotate_sign: str = "cross",
    smoothing_length: float = 2.0,
) -> np.ndarray:
    """The "hydro" vector from raw perception (the K nearest valid pedestrians are kept)."""
    terms = fluid_element_terms(perception, strategy, rotate_sign, smoothing_length)
    out = np.zeros(layout.size, dtype=np.float64)
    out[layout.terms] = np.concatenate(terms)
    out[layout.dt] = perception.dt
    out[layout.distance] = 1.0
    mask = np.asarray(perception.ped_mask, dtype=bool)
    pos = np.compress(mask, np.asarray(perception.ped_position, dtype=np.float64), axis=0)
    yaw = np.asarray(perception.ped_rel_yaw, dtype=np.float64)[mask]
    if not (np.isfinite(pos).all() and np.isfinite(yaw).all()):
        raise ValueError("pedestrian positions and yaws must be finite where ped_mask is set")
    dist = np.linalg.norm(pos, axis=-1)
    keep = np.argsort(dist, kind="stable")[: layout.k]
    n = len(keep)
    if n:
        yaw, dist = yaw[keep], dist[keep]
        out[layout.rel_yaw][:n] = np.angle(np.exp(1j * yaw))
        out[layout.distance][:n] = dist
        out[layout.mask][:n] = 1.0
        centrality = eigenvector_centrality(pos[keep])[1:]
        inverse = 1.0 / np.maximum(dist, MIN_GRAPH_DISTANCE)
        weighted = centrality * inverse
        out[layout.centrality][:n] = centrality
        out[layout.w_inverse][:n] = inverse
        out[layout.w_centrality][:n] = weighted
        sin, cos = np.sin(yaw), np.cos(yaw)
        for name, w in (("inverse", inverse), ("centrality", weighted)):
            amp, phase = layout.phasor(name)
            s, c = np.sum(w * sin), np.sum(w * cos)
            out[amp], out[phase] = np.hypot(s, c), np.arctan2(s, c)
    return out.astype(np.float32)


class HydroCombinedExtractor(CombinedExtractor):
    """SB3 ``CombinedExtractor`` over every key except "hydro": the network never sees it."""

    def __init__(self, observation_space: gym.spaces.Dict, cnn_output_dim: int = 256,
                 normalized_image: bool = False) -> None:
        visible = gym.spaces.Dict(
            {k: s for k, s in observation_space.spaces.items() if k != HYDRO_KEY}
        )
        if not visible.spaces:
            raise ValueError('the observation has no key other than "hydro"')
        super().__init__(visible, cnn_output_dim=cnn_output_dim,
                         normalized_image=normalized_image)

