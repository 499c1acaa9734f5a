"""The hidden "hydro" observation key and the extractor that ignores it."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from hydro_nav_policy.hydro_obs import (
    HYDRO_KEY,
    HydroCombinedExtractor,
    HydroObsLayout,
    build_hydro_obs,
    eigenvector_centrality,
)
from hydro_nav_policy.hydrodynamics import Perception, velocity_terms

BOX0 = np.array([0.3, 0.5, 1.7])
BOX1 = np.array([0.4, 0.6, 1.7])


def _perception(pos, rel_yaw, mask=None) -> Perception:
    pos = np.asarray(pos, dtype=float)
    n = len(pos)
    return Perception(
        agent_box_prev=BOX0, agent_box=BOX1, agent_velocity=np.array([1.0, 0.2, 0.0]),
        agent_yaw_rate=0.4, dt=0.5, ped_position=pos, ped_velocity=np.zeros((n, 2)),
        ped_box=np.tile(BOX0, (n, 1)), ped_rel_yaw=np.asarray(rel_yaw, dtype=float),
        ped_mask=np.ones(n, bool) if mask is None else np.asarray(mask),
    )


def test_layout():
    lay = HydroObsLayout(3)
    assert lay.size == 32
    assert (lay.rel_yaw, lay.distance, lay.mask, lay.centrality, lay.w_inverse,
            lay.w_centrality) == (slice(14, 17), slice(17, 20), slice(20, 23), slice(23, 26),
                                  slice(26, 29), slice(29, 32))
    assert lay.phasor("inverse") == (10, 11) and lay.phasor("centrality") == (12, 13)
    assert lay.space().shape == (32,)
    with pytest.raises(ValueError, match="k "):
        HydroObsLayout(0)


def test_build_keeps_k_nearest_valid_and_pads():
    lay = HydroObsLayout(3)
    p = _perception([[3.0, 4.0], [0.0, 1.0], [0.0, -2.0], [0.5, 0.0]], [0.1, 0.2, 7.0, 0.4],
                    mask=[True, True, True, False])
    h = build_hydro_obs(p, lay)
    assert h.dtype == np.float32 and lay.space().contains(h)
    np.testing.assert_allclose(h[lay.terms], np.concatenate(velocity_terms(
        BOX0, BOX1, p.agent_velocity, 0.4, 0.5)), rtol=1e-6)
    assert h[lay.dt] == pytest.approx(0.5)
    np.testing.assert_allclose(h[lay.distance], [1.0, 2.0, 5.0])
    np.testing.assert_allclose(h[lay.rel_yaw], [0.2, 7.0 - 2 * np.pi, 0.1], rtol=1e-6)
    np.testing.assert_allclose(h[lay.mask], [1, 1, 1])
    np.testing.assert_allclose(h[lay.w_inverse], [1.0, 0.5, 0.2])
    np.testing.assert_allclose(h[lay.w_centrality], h[lay.centrality] * [1.0, 0.5, 0.2],
                               rtol=1e-6)
    for name, w in (("inverse", h[lay.w_inverse]), ("centrality", h[lay.w_centrality])):
        amp, phase = lay.phasor(name)
        for theta in (0.0, 0.7, -2.0):  # R sin(phi - theta) = sum_i w_i sin(rel_i - theta)
            np.testing.assert_allclose(h[amp] * np.sin(h[phase] - theta),
                                       np.sum(w * np.sin(h[lay.rel_yaw] - theta)), atol=1e-6)
    h1 = build_hydro_obs(_perception([[0.0, 2.0]], [0.3]), lay)
    np.testing.assert_allclose(h1[lay.mask], [1, 0, 0])
    np.testing.assert_allclose(h1[lay.distance], [2.0, 1.0, 1.0])
    np.testing.assert_allclose(h1[lay.centrality][1:], [0, 0])
    np.testing.assert_allclose(h1[lay.w_inverse], [0.5, 0, 0])


def test_build_rejects_non_finite_valid_rows():
    with pytest.raises(ValueError, match="finite"):
        build_hydro_obs(_perception([[np.nan, 0.0]], [0.0]), HydroObsLayout(2))


def test_eigenvector_centrality_by_hand():
    # Agent alone with one pedestrian: two nodes, one edge, equal centrality.
    np.testing.assert_allclose(eigenvector_centrality(np.array([[2.0, 0.0]])), [1.0, 1.0])
    # Symmetric pair at (+-1, 0): adjacency [[0, 1, 1], [1, 0, 1/2], [1, 1/2, 0]]. With the
    # eigenvector (x, 1, 1): 2 = lambda x and x + 1/2 = lambda, so x^2 + x/2 - 2 = 0,
    # x = (-1/2 + sqrt(33/4)) / 2; scaled to a maximum of 1: (1, 1/x, 1/x).
    c = eigenvector_centrality(np.array([[1.0, 0.0], [-1.0, 0.0]]))
    x = (-0.5 + np.sqrt(8.25)) / 2
    np.testing.assert_allclose(c, [1.0, 1 / x, 1 / x])


def test_extractor_ignores_hydro_key():
    space = gym.spaces.Dict({
        "features": gym.spaces.Box(-1, 1, shape=(5,)),
        HYDRO_KEY: HydroObsLayout(2).space(),
    })
    ext = HydroCombinedExtractor(space)
    assert ext.features_dim == 5
    obs = {"features": th.randn(4, 5), HYDRO_KEY: th.randn(4, 26)}
    out1 = ext(obs)
    out2 = ext({**obs, HYDRO_KEY: th.randn(4, 26) * 100})
    assert th.equal(out1, out2)
    th.testing.assert_close(out1, obs["features"])
    with pytest.raises(ValueError, match="no key other"):
        HydroCombinedExtractor(gym.spaces.Dict({HYDRO_KEY: HydroObsLayout(2).space()}))


@pytest.mark.parametrize("strategy", ["agent", "crowd"])
def test_build_with_no_pedestrians(strategy):
    lay = HydroObsLayout(2)
    h = build_hydro_obs(_perception(np.zeros((0, 2)), np.zeros(0)), lay, strategy)
    assert np.all(np.isfinite(h))
    np.testing.assert_allclose(h[lay.mask], 0)
    np.testing.assert_allclose(h[[*lay.phasor("inverse"), *lay.phasor("centrality")]], 0)
    np.testing.assert_allclose(h[lay.terms][:3], [1.0, 0.2, 0.0])  # v_Trans either way
