"""The SB3 action -> body-frame velocity mapping."""

import numpy as np
import pytest
import torch as th

from hydro_nav_policy.actions import ActionMap

AM = ActionMap()  # v_fwd [-0.5, 1.5], v_lat [-0.5, 0.5], yaw [-1, 1], grid 5 x 3 x 5


def test_box_corners_and_centre():
    np.testing.assert_allclose(AM.box_to_velocity([-1, -1, -1]), [-0.5, -0.5, -1.0])
    np.testing.assert_allclose(AM.box_to_velocity([1, 1, 1]), [1.5, 0.5, 1.0])
    np.testing.assert_allclose(AM.box_to_velocity([0, 0, 0]), [0.5, 0.0, 0.0])
    np.testing.assert_allclose(AM.box_to_velocity([5, -5, 0.5]), [1.5, -0.5, 0.5])  # clipped


def test_box_inverse_roundtrip():
    rng = np.random.default_rng(0)
    a = rng.uniform(-1, 1, size=(50, 3))
    np.testing.assert_allclose(AM.velocity_to_box(AM.box_to_velocity(a)), a)


def test_grid_by_hand():
    assert AM.n_discrete == 75 and AM.grid.shape == (75, 3)
    np.testing.assert_allclose(AM.grid[0], [-0.5, -0.5, -1.0])
    np.testing.assert_allclose(AM.grid[-1], [1.5, 0.5, 1.0])
    # (i_fwd, i_lat, i_yaw) = (2, 1, 3) -> index (2 * 3 + 1) * 5 + 3 = 38 -> (0.5, 0.0, 0.5)
    np.testing.assert_allclose(AM.discrete_to_velocity(38), [0.5, 0.0, 0.5])
    assert AM.velocity_to_discrete(np.array([0.5, 0.0, 0.5])) == 38
    assert AM.velocity_to_discrete(np.array([0.6, 0.1, 0.4])) == 38  # nearest cell


def test_discrete_inverse_for_every_index():
    idx = np.arange(AM.n_discrete)
    np.testing.assert_array_equal(AM.velocity_to_discrete(AM.discrete_to_velocity(idx)), idx)


def test_single_cell_axis_is_the_midpoint():
    am = ActionMap(n_lateral=1)
    np.testing.assert_allclose(np.unique(am.grid[:, 1]), [0.0])


def test_spaces():
    assert AM.box_space().shape == (3,)
    assert AM.discrete_space().n == 75


def test_torch_matches_numpy_and_is_differentiable():
    a = th.tensor([[0.2, -0.4, 0.9], [-1.0, 1.0, 0.0]], requires_grad=True)
    v = AM.box_to_velocity_torch(a)
    np.testing.assert_allclose(v.detach().numpy(), AM.box_to_velocity(a.detach().numpy()),
                               rtol=1e-6)
    v.sum().backward()
    np.testing.assert_allclose(a.grad.numpy(), np.tile([1.0, 0.5, 1.0], (2, 1)))


def test_expected_velocity():
    probs = th.zeros(2, 75, dtype=th.float64)
    probs[0, 38] = 1.0
    probs[1] = 1.0 / 75
    v = AM.expected_velocity_torch(probs).numpy()
    np.testing.assert_allclose(v[0], [0.5, 0.0, 0.5])
    np.testing.assert_allclose(v[1], AM.grid.mean(0), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"v_forward": (1.0, 1.0)}, "v_forward"),
        ({"yaw_rate": (1.0, -1.0)}, "yaw_rate"),
        ({"v_lateral": (0.0, float("inf"))}, "v_lateral"),
        ({"n_forward": 0}, r"n_forward must be an integer in \[1, 101\]"),
        ({"n_yaw": 2.5}, "n_yaw"),
    ],
)
def test_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ActionMap(**kwargs)


def test_from_dict_and_errors():
    am = ActionMap.from_dict({"v_forward": [0.0, 2.0], "n_forward": 3})
    assert am.v_forward == (0.0, 2.0) and am.n_discrete == 45
    with pytest.raises(ValueError, match="unknown action keys"):
        ActionMap.from_dict({"v_up": [0, 1]})
    with pytest.raises(ValueError, match=r"\[0, 74\]"):
        AM.discrete_to_velocity(75)
