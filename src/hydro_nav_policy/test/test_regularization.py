"""L_speed (Eq. 12), L_posture (Eq. 13), the regularizer and its validated config."""

import math
from dataclasses import replace

import numpy as np
import pytest
import torch as th

from hydro_msgs_py.params import config_dir
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroObsLayout, build_hydro_obs
from hydro_nav_policy.hydrodynamics import Perception
from hydro_nav_policy.regularization import (
    HydroRegConfig,
    HydroRegularizer,
    load_regularization_yaml,
    posture_loss,
    posture_loss_phasor,
    speed_loss,
)

CFG = HydroRegConfig(k_pedestrians=2)
TERMS = [0.5, 0.1, 0.0, 0.2, 0.3, 0.0, -0.1, 0.1, 0.3]  # v_trans, v_deform, v_rotate
LAYOUT = HydroObsLayout(2)


def _hydro_key() -> th.Tensor:
    """Pedestrians at distance 2 (rel. yaw pi/2) and 1 (rel. yaw 0), dt = 0.5, given terms."""
    box = np.array([0.4, 0.6, 1.7])
    p = Perception(
        agent_box_prev=box,
        agent_box=box,
        agent_velocity=np.zeros(3),
        agent_yaw_rate=0.0,
        dt=0.5,
        ped_position=np.array([[0.0, 2.0], [1.0, 0.0]]),
        ped_velocity=np.zeros((2, 2)),
        ped_box=np.tile(box, (2, 1)),
        ped_rel_yaw=np.array([math.pi / 2, 0.0]),
        ped_mask=np.ones(2, bool),
    )
    h = build_hydro_obs(p, LAYOUT).astype(np.float64)
    h[LAYOUT.terms] = TERMS
    return th.tensor(h)[None]


H = _hydro_key()
# build_hydro_obs sorts by distance: pedestrian 0 is the one at 1 m (rel. yaw 0).
C_NEAR, C_FAR = H[0, LAYOUT.centrality].tolist()


def test_speed_loss_eq12_by_hand():
    v = th.tensor([[1.0, 0.0, 0.0]])
    v_hat = th.tensor([[0.5, 0.5, 0.3]])
    assert speed_loss(v, v_hat).item() == pytest.approx((0.25 + 0.25 + 0.09) / 3)


def test_speed_loss_gradient_only_through_v():
    v = th.tensor([[1.0, 0.0, 0.0]], requires_grad=True)
    v_hat = th.tensor([[0.5, 0.5, 0.0]], requires_grad=True)
    speed_loss(v, v_hat).backward()
    np.testing.assert_allclose(v.grad.numpy(), [[2 * 0.5 / 3, 2 * -0.5 / 3, 0.0]])
    assert v_hat.grad is None


def test_posture_eq13_by_hand_all_modes():
    yaw_rate, dt = th.tensor([1.0]), th.tensor([0.5])
    rel = th.tensor([[math.pi / 2, 0.0]])
    w = th.tensor([[0.5, 1.0]])
    c1, c2 = math.sin(math.pi / 2 - 0.5), math.sin(-0.5)  # o_a x o_i
    assert posture_loss(yaw_rate, dt, rel, w, "abs").item() == pytest.approx(abs(0.5 * c1 + c2))
    assert posture_loss(yaw_rate, dt, rel, w, "squared").item() == pytest.approx(
        (0.5 * c1 + c2) ** 2
    )
    assert posture_loss(yaw_rate, dt, rel, w, "sum_abs").item() == pytest.approx(
        0.5 * abs(c1) + abs(c2)
    )
    with pytest.raises(ValueError, match="posture_mode"):
        posture_loss(yaw_rate, dt, rel, w, "signed")


def test_phasor_form_equals_the_sum_over_pedestrians():
    g = th.Generator().manual_seed(0)
    rel = th.rand(50, 6, generator=g, dtype=th.float64) * 6 - 3
    w = th.rand(50, 6, generator=g, dtype=th.float64)
    yaw, dt = th.randn(50, generator=g, dtype=th.float64), th.rand(50, generator=g) + 0.1
    s, c = (w * rel.sin()).sum(-1), (w * rel.cos()).sum(-1)
    amp, phase = th.hypot(s, c), th.atan2(s, c)
    for mode in ("abs", "squared"):
        th.testing.assert_close(
            posture_loss_phasor(yaw, dt.double(), amp, phase, mode),
            posture_loss(yaw, dt.double(), rel, w, mode),
        )


def test_posture_term_is_the_cross_product_of_orientations():
    rng = np.random.default_rng(0)
    yaw_a = rng.uniform(-3, 3, 20)  # yaw_rate * dt with dt = 1
    yaw_i = rng.uniform(-3, 3, 20)
    o_a = np.stack([np.cos(yaw_a), np.sin(yaw_a), 0 * yaw_a], -1)
    o_i = np.stack([np.cos(yaw_i), np.sin(yaw_i), 0 * yaw_i], -1)
    cross_z = np.cross(o_a, o_i)[:, 2]
    for k in range(20):
        got = posture_loss(
            th.tensor(yaw_a[k : k + 1]), th.ones(1), th.tensor([[yaw_i[k]]]), th.ones(1, 1), "abs"
        )
        assert got.item() == pytest.approx(abs(cross_z[k]), abs=1e-12)


def test_aligned_or_opposite_orientation_costs_nothing():
    rel = th.tensor([[0.3, 0.3 + math.pi]], dtype=th.float64)
    got = posture_loss(
        th.tensor([0.6], dtype=th.float64),
        th.tensor([0.5], dtype=th.float64),
        rel,
        th.ones(1, 2, dtype=th.float64),
        "sum_abs",
    )
    assert got.item() == pytest.approx(0.0, abs=1e-12)


def test_v_hat_and_ablation_switches():
    reg = HydroRegularizer(CFG, ActionMap())
    np.testing.assert_allclose(reg.v_hat(H).numpy(), [[0.6, 0.5, 0.3]])
    reg = HydroRegularizer(replace(CFG, use_deform=False), ActionMap())
    np.testing.assert_allclose(reg.v_hat(H).numpy(), [[0.4, 0.2, 0.3]])
    reg = HydroRegularizer(replace(CFG, use_trans=False, use_rotate=False), ActionMap())
    np.testing.assert_allclose(reg.v_hat(H).numpy(), [[0.2, 0.3, 0.0]])


@pytest.mark.parametrize("mode", ["abs", "squared", "sum_abs"])
def test_regularizer_total_by_hand(mode):
    cfg = replace(CFG, speed_weight=2.0, gamma=0.1, posture_mode=mode)
    command = th.tensor([[1.0, 0.0, 1.0]], dtype=th.float64)  # (v_fwd, v_lat, yaw_rate)
    speed = ((1.0 - 0.6) ** 2 + 0.5**2 + 0.3**2) / 3
    near, far = math.sin(0.0 - 0.5), math.sin(math.pi / 2 - 0.5)  # o_a x o_i, theta = 0.5

    def posture(w_near, w_far):
        if mode == "sum_abs":
            return w_near * abs(near) + w_far * abs(far)
        total = w_near * near + w_far * far
        return abs(total) if mode == "abs" else total**2

    reg = HydroRegularizer(cfg, ActionMap())
    assert reg.command_losses(command, H).item() == pytest.approx(
        2.0 * speed + 0.1 * posture(1.0, 0.5)
    )
    reg_c = HydroRegularizer(replace(cfg, posture_weights="centrality"), ActionMap())
    assert reg_c.command_losses(command, H).item() == pytest.approx(
        2.0 * speed + 0.1 * posture(C_NEAR, 0.5 * C_FAR)
    )
    reg_off = HydroRegularizer(replace(cfg, use_posture=False), ActionMap())
    assert reg_off.command_losses(command, H).item() == pytest.approx(2.0 * speed)


def test_entry_points_agree_with_the_action_map():
    am = ActionMap()
    reg = HydroRegularizer(CFG, am)
    obs = {HYDRO_KEY: H.float()}
    a = th.tensor([[0.3, -0.2, 0.1]])
    v = am.box_to_velocity_torch(a)
    assert reg.from_box_action(a, obs).item() == pytest.approx(
        reg.command_losses(v, obs[HYDRO_KEY]).item(), rel=1e-6
    )
    logits = th.randn(1, am.n_discrete, generator=th.Generator().manual_seed(0))
    ev = am.expected_velocity_torch(th.softmax(logits / 2.0, -1))
    reg_q = HydroRegularizer(replace(CFG, softmax_temperature=2.0), am)
    assert reg_q.from_q_values(logits, obs).item() == pytest.approx(
        reg_q.command_losses(ev, obs[HYDRO_KEY]).item(), rel=1e-6
    )


@pytest.mark.parametrize("mode", ["abs", "sum_abs"])
def test_valid_mask_and_zero_padding_are_finite(mode):
    reg = HydroRegularizer(replace(CFG, posture_mode=mode), ActionMap())
    h = th.cat([H, th.zeros_like(H)])  # a recurrent batch's all-zero padding row
    v = th.tensor([[1.0, 0.0, 1.0], [5.0, 5.0, 5.0]], dtype=th.float64, requires_grad=True)
    loss = reg.command_losses(v, h, valid=th.tensor([True, False]))
    assert loss.item() == pytest.approx(reg.command_losses(v[:1], H).item())
    loss.backward()
    assert th.isfinite(v.grad).all() and (v.grad[1] == 0).all()


def test_no_selected_sample_and_all_forbidden_actions():
    reg = HydroRegularizer(CFG, ActionMap())
    v = th.tensor([[1.0, 0.0, 1.0]], dtype=th.float64, requires_grad=True)
    loss = reg.command_losses(v, H, valid=th.tensor([False]))  # all padding: no term
    loss.backward()
    assert loss.item() == 0.0 and (v.grad == 0).all()
    am = ActionMap()
    z = th.randn(1, am.n_discrete, dtype=th.float64)
    none_allowed = th.zeros(1, am.n_discrete)  # every logit -1e8 upstream: a uniform policy
    uniform = am.expected_velocity_torch(th.full((1, am.n_discrete), 1.0 / am.n_discrete))
    got = reg.losses(z, H, "logits", action_masks=none_allowed, log=False).item()
    assert got == pytest.approx(reg.command_losses(uniform.double(), H, log=False).item())


def test_flush_logs_means():
    class Logger:
        def __init__(self):
            self.values = {}

        def record(self, key, value):
            self.values[key] = value

    reg = HydroRegularizer(replace(CFG, gamma=0.0), ActionMap())
    v = th.tensor([[1.0, 0.0, 1.0]], dtype=th.float64)
    reg.command_losses(v, H)
    reg.command_losses(v * 0, H)
    reg.command_losses(v * 7, H, log=False)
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

    repo_yaml = config_dir() / "regularization.yaml"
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


def _random_hydro(n: int, seed: int = 0) -> th.Tensor:
    """(n + 1, size) float64 keys of random perceptions (0 to 3 pedestrians, random terms and
    dt) and one all-zero row (a recurrent batch's padding)."""
    rng = np.random.default_rng(seed)
    box = np.array([0.4, 0.6, 1.7])
    rows = []
    for _ in range(n):
        k = int(rng.integers(0, 4))
        p = Perception(
            agent_box_prev=box,
            agent_box=box,
            agent_velocity=np.zeros(3),
            agent_yaw_rate=0.0,
            dt=float(rng.uniform(0.05, 0.5)),
            ped_position=rng.uniform(-3, 3, (k, 2)),
            ped_velocity=np.zeros((k, 2)),
            ped_box=np.tile(box, (k, 1)),
            ped_rel_yaw=rng.uniform(-3, 3, k),
            ped_mask=np.ones(k, bool),
        )
        h = build_hydro_obs(p, LAYOUT).astype(np.float64)
        h[LAYOUT.terms] = rng.normal(size=9)
        rows.append(h)
    rows.append(np.zeros(LAYOUT.size))
    return th.tensor(np.stack(rows))


def _reference(
    cfg: HydroRegConfig, command: th.Tensor, h: th.Tensor, valid: th.Tensor | None
) -> th.Tensor:
    """Eq. 11-13 written out with the public per-term functions (per-pedestrian sums)."""
    switches = [cfg.use_trans, cfg.use_deform, cfg.use_rotate]
    v_hat = sum(h[:, 3 * i : 3 * i + 3] for i in range(3) if switches[i])
    linear = th.cat([command[:, :2], th.zeros_like(command[:, 2:])], 1)
    total = cfg.speed_weight * speed_loss(linear, v_hat, valid)
    if cfg.use_posture:
        weight = h[
            :, LAYOUT.w_centrality if cfg.posture_weights == "centrality" else LAYOUT.w_inverse
        ]
        total = total + cfg.gamma * posture_loss(
            command[:, 2], h[:, LAYOUT.dt], h[:, LAYOUT.rel_yaw], weight, cfg.posture_mode, valid
        )
    return total


@pytest.mark.parametrize("kind", ["command", "box", "probs", "logits", "masked", "q_values"])
@pytest.mark.parametrize("mode", ["abs", "squared", "sum_abs"])
@pytest.mark.parametrize("masked", [False, True])
def test_fused_loss_and_gradient_equal_the_equations(kind, mode, masked):
    am = ActionMap(yaw_rate=(-0.8, 1.2))  # a yaw range off centre
    h = _random_hydro(11, seed=len(kind) + len(mode))
    g = th.Generator().manual_seed(1)
    n = 3 if kind in ("command", "box") else am.n_discrete
    x = th.randn(len(h), n, generator=g, dtype=th.float64)
    if kind == "probs":
        x = th.softmax(x, -1)
    x.requires_grad_(True)
    valid = th.arange(len(h)) < len(h) - 1 if masked else None
    # MaskablePPO's masks: 0 forbids an action (about a third of them here; never all)
    allowed = (th.rand(len(h), n, generator=g) > 0.3).float()
    allowed[:, 0] = 1.0
    forbidden = th.full_like(x, -1e8)
    to_command = {
        "command": lambda a: a,
        "box": am.box_to_velocity_torch,
        "probs": am.expected_velocity_torch,
        "logits": lambda z: am.expected_velocity_torch(th.softmax(z, -1)),
        "masked": lambda z: am.expected_velocity_torch(
            th.softmax(th.where(allowed.bool(), z, forbidden), -1)
        ),
        "q_values": lambda q: am.expected_velocity_torch(th.softmax(q / 0.7, -1)),
    }[kind]
    for cfg in (
        replace(CFG, posture_mode=mode, speed_weight=1.7, gamma=0.3),
        replace(CFG, posture_mode=mode, posture_weights="centrality", use_deform=False),
        replace(CFG, posture_mode=mode, use_posture=False, use_trans=False),
        replace(CFG, posture_mode=mode, speed_weight=0.0),
    ):
        reg = HydroRegularizer(replace(cfg, softmax_temperature=0.7), am)

        def got_loss(log=True, reg=reg):
            if kind == "masked":
                return reg.losses(x, h, "logits", valid, log, action_masks=allowed)
            return reg.losses(x, h, kind, valid, log)

        got = got_loss()
        want = _reference(cfg, to_command(x), h, valid)
        th.testing.assert_close(got, want)
        (grad_got,) = th.autograd.grad(got, x)
        (grad_want,) = th.autograd.grad(want, x)
        th.testing.assert_close(grad_got, grad_want)
        if masked:
            assert (grad_got[-1] == 0).all()
        if kind == "masked":
            assert (grad_got[allowed == 0] == 0).all()
        with th.no_grad():  # TRPO's line search: the value alone
            th.testing.assert_close(got_loss(log=False), want)


def test_fused_loss_in_float32_matches_float64():
    h = _random_hydro(64)
    a = th.rand(len(h), 3, generator=th.Generator().manual_seed(2), dtype=th.float64) * 2 - 1
    reg = HydroRegularizer(CFG, ActionMap())
    obs64, obs32 = {HYDRO_KEY: h}, {HYDRO_KEY: h.float()}
    th.testing.assert_close(
        reg.from_box_action(a.float(), obs32).double(),
        reg.from_box_action(a, obs64),
        rtol=1e-5,
        atol=1e-6,
    )


def test_strided_output_gives_the_same_loss_and_gradient():
    h = _random_hydro(6)
    x = th.randn(3, len(h), generator=th.Generator().manual_seed(3), dtype=th.float64)
    x.requires_grad_(True)
    reg = HydroRegularizer(CFG, ActionMap())
    strided, dense = reg.losses(x.t(), h, "box"), reg.losses(x.t().contiguous(), h, "box")
    th.testing.assert_close(strided, dense)
    th.testing.assert_close(th.autograd.grad(strided, x)[0], th.autograd.grad(dense, x)[0])
