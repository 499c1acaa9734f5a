"""L_speed (Eq. 12), L_posture (Eq. 13), the regularizer and its validated config."""

import math
from dataclasses import replace

import numpy as np
import pytest
import torch as th

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroObsLayout
from hydro_nav_policy.regularization import (
    HydroRegConfig,
    HydroRegularizer,
    load_regularization_yaml,
    posture_loss,
    speed_loss,
)

CFG = HydroRegConfig(k_pedestrians=2)


def _hydro(terms, dt, rel_yaw, dist, mask, centrality=(1.0, 1.0)) -> th.Tensor:
    lay = HydroObsLayout(2)
    h = th.zeros(1, lay.size, dtype=th.float64)
    h[0, lay.terms] = th.tensor(terms, dtype=th.float64)
    h[0, lay.dt] = dt
    h[0, lay.rel_yaw] = th.tensor(rel_yaw, dtype=th.float64)
    h[0, lay.distance] = th.tensor(dist, dtype=th.float64)
    h[0, lay.mask] = th.tensor(mask, dtype=th.float64)
    h[0, lay.centrality] = th.tensor(centrality, dtype=th.float64)
    return h


TERMS = [0.5, 0.1, 0.0, 0.2, 0.3, 0.0, -0.1, 0.1, 0.3]  # v_trans, v_deform, v_rotate
H = _hydro(TERMS, 0.5, [math.pi / 2, 0.0], [2.0, 1.0], [1.0, 1.0], centrality=[0.5, 1.0])


def test_speed_loss_eq12_by_hand():
    v = th.tensor([[1.0, 0.0, 9.0]])  # third component (yaw rate) is not a velocity
    v_hat = th.tensor([[0.5, 0.5, 0.3]])
    assert speed_loss(v, v_hat).item() == pytest.approx((0.25 + 0.25 + 0.09) / 3)


def test_speed_loss_gradient_only_through_v():
    v = th.tensor([[1.0, 0.0, 0.0]], requires_grad=True)
    v_hat = th.tensor([[0.5, 0.5, 0.0]], requires_grad=True)
    speed_loss(v, v_hat).sum().backward()
    np.testing.assert_allclose(v.grad.numpy(), [[2 * 0.5 / 3, 2 * -0.5 / 3, 0.0]])
    assert v_hat.grad is None


def test_posture_eq13_by_hand_all_modes():
    yaw_rate, dt = th.tensor([1.0]), th.tensor([0.5])
    rel = th.tensor([[math.pi / 2, 0.0]])
    w = th.tensor([[0.5, 1.0]])
    c1, c2 = math.sin(math.pi / 2 - 0.5), math.sin(-0.5)  # o_a x o_i
    assert posture_loss(yaw_rate, dt, rel, w, "abs").item() == pytest.approx(
        abs(0.5 * c1 + c2))
    assert posture_loss(yaw_rate, dt, rel, w, "squared").item() == pytest.approx(
        (0.5 * c1 + c2) ** 2)
    assert posture_loss(yaw_rate, dt, rel, w, "sum_abs").item() == pytest.approx(
        0.5 * abs(c1) + abs(c2))
    with pytest.raises(ValueError, match="posture_mode"):
        posture_loss(yaw_rate, dt, rel, w, "signed")


def test_posture_term_is_the_cross_product_of_orientations():
    rng = np.random.default_rng(0)
    yaw_a = rng.uniform(-3, 3, 20)  # yaw_rate * dt with dt = 1
    yaw_i = rng.uniform(-3, 3, 20)
    o_a = np.stack([np.cos(yaw_a), np.sin(yaw_a), 0 * yaw_a], -1)
    o_i = np.stack([np.cos(yaw_i), np.sin(yaw_i), 0 * yaw_i], -1)
    cross_z = np.cross(o_a, o_i)[:, 2]
    got = posture_loss(th.tensor(yaw_a), th.ones(20), th.tensor(yaw_i)[:, None],
                       th.ones(20, 1), "abs")
    np.testing.assert_allclose(got.numpy(), np.abs(cross_z), atol=1e-12)


def test_aligned_or_opposite_orientation_costs_nothing():
    rel = th.tensor([[0.3, 0.3 + math.pi]])
    got = posture_loss(th.tensor([0.6]), th.tensor([0.5]), rel, th.ones(1, 2), "sum_abs")
    assert got.item() == pytest.approx(0.0, abs=1e-6)  # float32


def test_v_hat_and_ablation_switches():
    reg = HydroRegularizer(CFG, ActionMap())
    np.testing.assert_allclose(reg.v_hat(H).numpy(), [[0.6, 0.5, 0.3]])
    reg = HydroRegularizer(replace(CFG, use_deform=False), ActionMap())
    np.testing.assert_allclose(reg.v_hat(H).numpy(), [[0.4, 0.2, 0.3]])
    reg = HydroRegularizer(replace(CFG, use_trans=False, use_rotate=False), ActionMap())
    np.testing.assert_allclose(reg.v_hat(H).numpy(), [[0.2, 0.3, 0.0]])


def test_regularizer_total_by_hand():
    cfg = replace(CFG, speed_weight=2.0, gamma=0.1)
    reg = HydroRegularizer(cfg, ActionMap())
    velocity = th.tensor([[1.0, 0.0, 1.0]], dtype=th.float64)  # (v_fwd, v_lat, yaw_rate)
    speed = ((1.0 - 0.6) ** 2 + 0.5**2 + 0.3**2) / 3
    posture = abs(0.5 * math.sin(math.pi / 2 - 0.5) + math.sin(-0.5))  # w = 1/d = (1/2, 1)
    assert reg.losses(velocity, H).item() == pytest.approx(2.0 * speed + 0.1 * posture)
    reg_c = HydroRegularizer(replace(cfg, posture_weights="centrality"), ActionMap())
    posture_c = abs(0.5 * 0.5 * math.sin(math.pi / 2 - 0.5) + math.sin(-0.5))
    assert reg_c.losses(velocity, H).item() == pytest.approx(2.0 * speed + 0.1 * posture_c)
    reg_off = HydroRegularizer(replace(cfg, use_posture=False), ActionMap())
    assert reg_off.losses(velocity, H).item() == pytest.approx(2.0 * speed)


def test_entry_points_agree():
    am = ActionMap()
    reg = HydroRegularizer(CFG, am)
    obs = {HYDRO_KEY: H.float()}
    a = th.tensor([[0.3, -0.2, 0.1]])
    v = am.box_to_velocity_torch(a)
    assert reg.from_box_action(a, obs).item() == pytest.approx(reg.losses(v, obs[HYDRO_KEY]).item())
    logits = th.randn(1, am.n_discrete, generator=th.Generator().manual_seed(0))
    ev = am.expected_velocity_torch(th.softmax(logits / 2.0, -1))
    reg_q = HydroRegularizer(replace(CFG, softmax_temperature=2.0), am)
    assert reg_q.from_q_values(logits, obs).item() == pytest.approx(
        reg_q.losses(ev, obs[HYDRO_KEY]).item(), rel=1e-6)


def test_valid_mask_and_zero_padding_are_finite():
    reg = HydroRegularizer(CFG, ActionMap())
    h = th.cat([H, th.zeros_like(H)])  # a recurrent batch's all-zero padding row
    v = th.tensor([[1.0, 0.0, 1.0], [5.0, 5.0, 5.0]], dtype=th.float64, requires_grad=True)
    loss = reg.losses(v, h, valid=th.tensor([True, False]))
    assert loss.item() == pytest.approx(reg.losses(v[:1], H).item())
    loss.backward()
    assert th.isfinite(v.grad).all() and (v.grad[1] == 0).all()


def test_flush_logs_means():
    class Logger:
        def __init__(self):
            self.values = {}

        def record(self, key, value):
            self.values[key] = value

    reg = HydroRegularizer(replace(CFG, gamma=0.0), ActionMap())
    v = th.tensor([[1.0, 0.0, 1.0]], dtype=th.float64)
    reg.losses(v, H)
    reg.losses(v * 0, H)
    reg.losses(v * 7, H, log=False)
    logger = Logger()
    reg.flush(logger)
    expected = 0.5 * (((0.4**2 + 0.25 + 0.09) / 3) + ((0.36 + 0.25 + 0.09) / 3))
    assert logger.values["train/hydro_speed_loss"] == pytest.approx(expected)
    assert logger.values["train/hydro_posture_loss"] == 0.0
    reg.flush(logger := Logger())
    assert logger.values == {}


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("speed_weight", -1.0, r"speed_weight must be a number in \[0.0, 1000.0\]"),
        ("gamma", 1e4, "gamma must be"),
        ("softmax_temperature", 0.0, "softmax_temperature"),
        ("smoothing_length", "2", "smoothing_length"),
        ("k_pedestrians", 2.5, "k_pedestrians"),
        ("k_pedestrians", 0, r"k_pedestrians must be a number in \[1, 256\]"),
        ("posture_mode", "signed", "posture_mode must be one of"),
        ("posture_weights", "pagerank", "posture_weights"),
        ("strategy", "swarm", "strategy"),
        ("rotate_sign", "minus", "rotate_sign"),
        ("use_trans", 1, "use_trans must be true or false"),
        ("enabled", "yes", "enabled"),
    ],
)
def test_config_validation_names_key_and_range(key, value, match):
    with pytest.raises(ValueError, match=match):
        HydroRegConfig(**{key: value})


def test_config_yaml(tmp_path):
    from pathlib import Path

    repo_yaml = Path(__file__).resolve().parents[3] / "config" / "regularization.yaml"
    cfg, am = load_regularization_yaml(repo_yaml)
    assert cfg == HydroRegConfig() and am == ActionMap()
    assert HydroRegConfig.from_dict(cfg.to_dict()) == cfg
    bad = tmp_path / "bad.yaml"
    bad.write_text("regularization:\n  gamma: -2\n")
    with pytest.raises(ValueError, match="gamma"):
        load_regularization_yaml(bad)
    bad.write_text("regularization:\n  gama: 2\n")
    with pytest.raises(ValueError, match="unknown regularization keys"):
        load_regularization_yaml(bad)
    bad.write_text("regularisation: {}\n")
    with pytest.raises(ValueError, match="unknown top-level keys"):
        load_regularization_yaml(bad)
