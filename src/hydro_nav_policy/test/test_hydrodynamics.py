"""Hand-worked checks of Eq. 3-10 and of the crowd fluid element."""

import numpy as np
import pytest

from hydro_nav_policy import hydrodynamics as hd

B = np.array([0.3, 0.5, 1.7])
B_NEXT = np.array([0.4, 0.6, 1.7])
V = np.array([1.0, 0.2, 0.0])
OMEGA = 0.4
DT = 0.5


def eq10_deform(b: np.ndarray, bn: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """v_Deform exactly as printed in Eq. 10."""
    dx, dy = bn[..., 0] - b[..., 0], bn[..., 1] - b[..., 1]
    sx, sy = bn[..., 0] + b[..., 0], bn[..., 1] + b[..., 1]
    x = (3 * dx * sx + dy * sy) / (2 * dt * sx)
    y = (-dx * sx + dy * sy) / (2 * dt * sy)
    return np.stack([x, y, np.zeros_like(x)], -1)


def test_dr_eq4():
    np.testing.assert_allclose(hd.half_extent_displacement(B, B_NEXT), [0.35, 0.55, 1.7])


def test_deformation_tensor_eq7_to_9_by_hand():
    e = hd.deformation_tensor(B, B_NEXT, DT)
    e_xx = 2 * 0.1 / (0.5 * 0.7)
    e_yy = 2 * 0.1 / (0.5 * 1.1)
    e_xy = (0.1 / 1.1 + 0.1 / 0.7) / 0.5
    expected = np.array([[e_xx, e_xy, 0], [-e_xy, e_yy, 0], [0, 0, 0]])
    np.testing.assert_allclose(e, expected)
    np.testing.assert_allclose(e[0, 0], 4 / 7)
    np.testing.assert_allclose(e[1, 1], 4 / 11)


def test_velocity_terms_by_hand():
    vt, vd, vr = hd.velocity_terms(B, B_NEXT, V, OMEGA, DT)
    np.testing.assert_allclose(vt, V)
    # Eq. 10: ((3*0.1*0.7 + 0.1*1.1) / (2*0.5*0.7), (-0.1*0.7 + 0.1*1.1) / (2*0.5*1.1), 0)
    np.testing.assert_allclose(vd, [16 / 35, 2 / 55, 0.0])
    np.testing.assert_allclose(vr, [-0.4 * 0.55, 0.4 * 0.35, 0.0])
    _, _, vr_paper = hd.velocity_terms(B, B_NEXT, V, OMEGA, DT, rotate_sign="paper")
    np.testing.assert_allclose(vr_paper, [0.4 * 0.55, 0.4 * 0.35, 0.0])


def test_rotate_cross_is_true_cross_product():
    dr = hd.half_extent_displacement(B, B_NEXT)
    np.testing.assert_allclose(
        hd.rotation_velocity(OMEGA, dr), np.cross([0.0, 0.0, OMEGA], dr)
    )


def test_predict_velocity_sum_and_ablation():
    full = hd.predict_velocity(B, B_NEXT, V, OMEGA, DT)
    np.testing.assert_allclose(full, [1 + 16 / 35 - 0.22, 0.2 + 2 / 55 + 0.14, 0.0])
    only_t = hd.predict_velocity(B, B_NEXT, V, OMEGA, DT, terms=("trans",))
    np.testing.assert_allclose(only_t, V)
    no_rot = hd.predict_velocity(B, B_NEXT, V, OMEGA, DT, terms=("trans", "deform"))
    np.testing.assert_allclose(no_rot, [1 + 16 / 35, 0.2 + 2 / 55, 0.0])
    paper = hd.predict_velocity(B, B_NEXT, V, OMEGA, DT, rotate_sign="paper")
    np.testing.assert_allclose(paper, [1 + 16 / 35 + 0.22, 0.2 + 2 / 55 + 0.14, 0.0])


def test_e_dot_dr_equals_printed_eq10_for_random_boxes():
    rng = np.random.default_rng(0)
    b = rng.uniform(0.1, 2.0, size=(500, 3))
    bn = rng.uniform(0.1, 2.0, size=(500, 3))
    dt = rng.uniform(0.01, 1.0, size=500)
    v = rng.normal(size=(500, 3))
    _, vd, _ = hd.velocity_terms(b, bn, v, rng.normal(size=500), dt)
    np.testing.assert_allclose(vd, eq10_deform(b, bn, dt), rtol=1e-10, atol=1e-12)


def test_batched_leading_dims():
    b = np.broadcast_to(B, (4, 2, 3))
    vh = hd.predict_velocity(b, np.broadcast_to(B_NEXT, (4, 2, 3)), V, np.full((4, 2), OMEGA), DT)
    assert vh.shape == (4, 2, 3)
    np.testing.assert_allclose(vh[3, 1], hd.predict_velocity(B, B_NEXT, V, OMEGA, DT))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"b": np.array([0.0, 0.5, 1.7])}, "zero or negative"),
        ({"b_next": np.array([0.4, -0.6, 1.7])}, "zero or negative"),
        ({"dt": 0.0}, "dt must be > 0"),
        ({"dt": -1.0}, "dt must be > 0"),
        ({"v": np.array([np.nan, 0.0, 0.0])}, "non-finite"),
        ({"omega_z": np.inf}, "non-finite"),
        ({"b": np.array([0.3, 0.5])}, "last dimension of 3"),
        ({"rotate_sign": "minus"}, "rotate_sign"),
    ],
)
def test_degenerate_input_errors(kwargs, match):
    args = {"b": B, "b_next": B_NEXT, "v": V, "omega_z": OMEGA, "dt": DT} | kwargs
    with pytest.raises(ValueError, match=match):
        hd.velocity_terms(**args)


def test_unknown_term_and_strategy():
    with pytest.raises(ValueError, match="terms"):
        hd.predict_velocity(B, B_NEXT, V, OMEGA, DT, terms=("trans", "spin"))
    with pytest.raises(ValueError, match="strategy"):
        hd.fluid_element_terms(_perception(np.zeros((0, 2)), np.zeros((0, 2))), "swarm")


def _perception(pos: np.ndarray, vel: np.ndarray, agent_v=(0.0, 0.0, 0.0)) -> hd.Perception:
    n = len(pos)
    return hd.Perception(
        agent_box_prev=np.array([1.0, 1.0, 1.7]),
        agent_box=np.array([1.0, 1.0, 1.7]),
        agent_velocity=np.asarray(agent_v, dtype=float),
        agent_yaw_rate=0.3,
        dt=0.5,
        ped_position=pos,
        ped_velocity=vel,
        ped_box=np.tile([1.0, 1.0, 1.7], (n, 1)),
        ped_rel_yaw=np.zeros(n),
        ped_mask=np.ones(n, dtype=bool),
    )


def test_agent_strategy_is_literal_eq10():
    p = _perception(np.zeros((0, 2)), np.zeros((0, 2)), agent_v=(1.0, 0.0, 0.0))
    p = hd.Perception(**{**p.__dict__, "agent_box_prev": B, "agent_box": B_NEXT})
    terms = hd.fluid_element_terms(p, "agent")
    expected = hd.velocity_terms(B, B_NEXT, p.agent_velocity, 0.3, 0.5)
    for got, exp in zip(terms, expected, strict=True):
        np.testing.assert_allclose(got, exp)


def test_sph_kernel_poly6_by_hand():
    h = 2.0
    np.testing.assert_allclose(hd.sph_kernel(np.array(1.0), h), 4 / (np.pi * 256) * 27)
    assert hd.sph_kernel(np.array(2.5), h) == 0.0


def test_crowd_single_pedestrian_by_hand():
    # Agent at rest at the origin (mass 1), one pedestrian (mass 1) at (1, 0) moving at (1, 0),
    # h = 2: W(0) : W(1) = 64 : 27, so v0 = 27/91 (1, 0).
    p = _perception(np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]))
    v0, grad = hd.crowd_flow(
        p.ped_position, p.ped_velocity, p.ped_box, p.ped_mask, p.agent_velocity, p.agent_box,
        smoothing_length=2.0, ridge=0.05,
    )
    np.testing.assert_allclose(v0, [27 / 91, 0.0])
    # G_xx = w1 (64/91) / (w1 + 0.05 * 4 * w_sum), w_sum = w1 * 91/27
    g_xx = (64 / 91) / (1 + 0.2 * 91 / 27)
    np.testing.assert_allclose(grad, [[g_xx, 0.0], [0.0, 0.0]], atol=1e-12)
    vt, vd, vr = hd.fluid_element_terms(p, "crowd", smoothing_length=2.0)
    np.testing.assert_allclose(vt, [27 / 91, 0.0, 0.0])
    np.testing.assert_allclose(vd, [g_xx * 1.0, 0.0, 0.0], atol=1e-12)  # dr_x = 1
    np.testing.assert_allclose(vr, 0.0, atol=1e-12)


def test_crowd_recovers_linear_field_strain_and_vorticity():
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    pos = np.stack([np.cos(angles), np.sin(angles)], -1)
    g_true = np.array([[0.1, 0.3], [-0.2, 0.05]])
    v_c = np.array([0.8, -0.1])
    vel = v_c + pos @ g_true.T
    p = _perception(pos, vel, agent_v=(*v_c, 0.0))
    v0, grad = hd.crowd_flow(
        pos, vel, p.ped_box, p.ped_mask, p.agent_velocity, p.agent_box, 2.0, ridge=0.0
    )
    np.testing.assert_allclose(v0, v_c, atol=1e-12)
    np.testing.assert_allclose(grad, g_true, atol=1e-12)


def test_crowd_uniform_flow_has_no_deform_or_rotation():
    rng = np.random.default_rng(1)
    pos = rng.uniform(-1.5, 1.5, size=(6, 2))
    vel = np.tile([1.2, 0.3], (6, 1))
    vt, vd, vr = hd.fluid_element_terms(_perception(pos, vel, (1.2, 0.3, 0.0)), "crowd")
    np.testing.assert_allclose(vt, [1.2, 0.3, 0.0], atol=1e-12)
    np.testing.assert_allclose(vd, 0.0, atol=1e-12)
    np.testing.assert_allclose(vr, 0.0, atol=1e-12)


def test_crowd_rigid_rotation_gives_vorticity():
    # Field v = w z x r (rigid rotation, w = 0.5): no strain, omega_z = w.
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    pos = 1.2 * np.stack([np.cos(angles), np.sin(angles)], -1)
    vel = 0.5 * np.stack([-pos[:, 1], pos[:, 0]], -1)
    _, vd, vr = hd.crowd_velocity_terms(
        np.array([1.0, 1.0, 1.7]), np.array([1.0, 1.0, 1.7]), np.zeros(3), pos, vel,
        np.tile([1.0, 1.0, 1.7], (12, 1)), np.ones(12, bool),
    )
    np.testing.assert_allclose(vd, 0.0, atol=1e-12)
    assert vr[0] < 0 < vr[1]  # omega x dr with dr = (1, 1, 1.7) and omega_z > 0
    np.testing.assert_allclose(vr[0], -vr[1])


def test_crowd_no_neighbours_falls_back_to_agent_velocity():
    p = _perception(np.array([[5.0, 0.0]]), np.array([[3.0, 0.0]]), agent_v=(0.7, 0.1, 0.0))
    vt, vd, vr = hd.fluid_element_terms(p, "crowd", smoothing_length=2.0)
    np.testing.assert_allclose(vt, [0.7, 0.1, 0.0])
    np.testing.assert_allclose(vd, 0.0)
    np.testing.assert_allclose(vr, 0.0)


def test_crowd_masked_rows_are_ignored():
    pos = np.array([[0.5, 0.0], [np.nan, np.nan]])  # padding may be NaN
    p = _perception(pos, np.array([[1.0, 0.0], [np.nan, 9.0]]))
    p2 = hd.Perception(**{**p.__dict__, "ped_mask": np.array([True, False])})
    p1 = _perception(pos[:1], np.array([[1.0, 0.0]]))
    for a, b in zip(hd.fluid_element_terms(p2, "crowd"), hd.fluid_element_terms(p1, "crowd"),
                    strict=True):
        np.testing.assert_allclose(a, b)


def test_crowd_rejects_non_finite_valid_rows():
    p = _perception(np.array([[0.5, np.inf]]), np.array([[1.0, 0.0]]))
    with pytest.raises(ValueError, match="ped_position contains non-finite"):
        hd.fluid_element_terms(p, "crowd")


def test_velocities_from_positions():
    v = hd.velocities_from_positions(np.zeros((3, 2)), np.ones((3, 2)), 0.5)
    np.testing.assert_allclose(v, 2.0)
    with pytest.raises(ValueError, match="dt"):
        hd.velocities_from_positions(np.zeros((3, 2)), np.ones((3, 2)), 0.0)
