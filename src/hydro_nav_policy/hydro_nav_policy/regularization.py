"""Hydrodynamics Regularization losses (paper Sec. III-C, Eq. 11-13), torch.

``Loss = L_actor + L_speed + L_posture`` (Eq. 11). The per-step inputs come from the "hydro"
observation key (``hydro_obs.HydroObsLayout``); the commanded velocity comes from the policy's
output through ``actions.ActionMap`` (differentiable). Everything the algorithms add to their
``train()`` goes through ``HydroRegularizer``: the shared math lives here only.
``speed_loss``, ``posture_loss`` and ``posture_loss_phasor`` are the equations term by term;
``HydroRegularizer`` evaluates the same sums fused, with their gradient, in a few tensor
operations per update (the tests hold it to the term-by-term forms, value and gradient).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, NamedTuple

import torch as th
import yaml
from torch.autograd.function import once_differentiable
from torch.nn import functional as F  # noqa: N812 (the torch convention)

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroObsLayout
from hydro_nav_policy.hydrodynamics import ROTATE_SIGNS, STRATEGIES

POSTURE_MODES: tuple[str, ...] = ("abs", "squared", "sum_abs")
POSTURE_WEIGHTS: tuple[str, ...] = ("inverse_distance", "centrality")

_RANGES: dict[str, tuple[float, float]] = {
    "speed_weight": (0.0, 1000.0),
    "gamma": (0.0, 1000.0),
    "smoothing_length": (1e-3, 100.0),
    "softmax_temperature": (1e-3, 1000.0),
    "k_pedestrians": (1, 256),
}
_CHOICES: dict[str, tuple[str, ...]] = {
    "posture_mode": POSTURE_MODES,
    "posture_weights": POSTURE_WEIGHTS,
    "strategy": STRATEGIES,
    "rotate_sign": ROTATE_SIGNS,
}


@dataclass(frozen=True)
class HydroRegConfig:
    """Weights and switches of the regularizer (Table II ablation); saved with the model.

    ``enabled=False`` makes every algorithm's ``train()`` identical to upstream.
    ``posture_mode``: ``"abs"`` = gamma |sum_i w_i (o_a x o_i)|, ``"squared"`` = gamma
    (sum_i w_i (o_a x o_i))^2, ``"sum_abs"`` = gamma sum_i w_i |o_a x o_i|;
    ``posture_weights``: w_i = 1/d_i (Eq. 13) or c_i/d_i with c_i the eigenvector centrality.
    ``strategy``, ``rotate_sign``, ``smoothing_length`` and ``k_pedestrians`` describe how the
    "hydro" key is built (env side); ``softmax_temperature`` is tau of the DQN-family policy
    softmax(Q / tau).
    """

    enabled: bool = True
    speed_weight: float = 1.0
    use_trans: bool = True
    use_deform: bool = True
    use_rotate: bool = True
    use_posture: bool = True
    gamma: float = 0.1
    posture_mode: str = "abs"
    posture_weights: str = "inverse_distance"
    strategy: str = "agent"
    rotate_sign: str = "cross"
    smoothing_length: float = 2.0
    k_pedestrians: int = 8
    softmax_temperature: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "bool" and not isinstance(value, bool):
                raise ValueError(f"{f.name} must be true or false, got {value!r}")
            if f.name in _CHOICES and value not in _CHOICES[f.name]:
                raise ValueError(f"{f.name} must be one of {_CHOICES[f.name]}, got {value!r}")
            if f.name in _RANGES:
                lo, hi = _RANGES[f.name]
                kind = int if f.type == "int" else (int, float)
                if isinstance(value, bool) or not isinstance(value, kind) or not lo <= value <= hi:
                    raise ValueError(f"{f.name} must be a number in [{lo}, {hi}], got {value!r}")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HydroRegConfig:
        """Build from a mapping; unknown keys are an error naming them."""
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown regularization keys {sorted(unknown)}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (YAML/JSON friendly)."""
        return asdict(self)

    @property
    def layout(self) -> HydroObsLayout:
        """Layout of the "hydro" key this config expects."""
        return HydroObsLayout(self.k_pedestrians)


def load_regularization_yaml(path: str | Path) -> tuple[HydroRegConfig, ActionMap]:
    """Read ``regularization:`` and ``actions:`` sections of a YAML file (both optional)."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    unknown = set(data) - {"regularization", "actions"}
    if unknown:
        raise ValueError(f"{path}: unknown top-level keys {sorted(unknown)}")
    return (HydroRegConfig.from_dict(data.get("regularization") or {}),
            ActionMap.from_dict(data.get("actions") or {}))


def speed_loss(velocity: th.Tensor, v_hat: th.Tensor, valid: th.Tensor | None = None
               ) -> th.Tensor:
    """L_speed = MSE(v, v_hat) = ||v - v_hat||^2 / 3 (Eq. 12), averaged over the batch.

    ``velocity`` (B, 3) is the commanded linear velocity (v_x, v_y, v_z), ``v_hat`` (B, 3) the
    target (an observation: no gradient); ``valid`` (B,) bool selects samples.
    """
    if valid is not None:
        velocity, v_hat = velocity[valid], v_hat[valid]
    return F.mse_loss(velocity, v_hat.detach())


def _reduce_posture(signed_sum: th.Tensor, mode: str) -> th.Tensor:
    if mode == "abs":
        return signed_sum.abs()
    if mode == "squared":
        return signed_sum.square()
    raise ValueError(f"posture_mode must be one of {POSTURE_MODES}, got {mode!r}")


def _mean(x: th.Tensor, valid: th.Tensor | None) -> th.Tensor:
    return x.mean() if valid is None else x[valid].mean()


def posture_loss(yaw_rate: th.Tensor, dt: th.Tensor, rel_yaw: th.Tensor, weight: th.Tensor,
                 mode: str = "abs", valid: th.Tensor | None = None) -> th.Tensor:
    """L_posture / gamma = sum_i w_i (o_a x o_i) (Eq. 13), magnitude per ``mode``, batch mean.

    o_a is the agent's orientation after turning theta = yaw_rate * dt, so
    o_a x o_i = sin(rel_yaw_i - theta). ``weight`` (B, K) is w_i, 0 on padding.
    """
    cross = th.sin(th.addcmul(rel_yaw, yaw_rate.unsqueeze(-1), dt.unsqueeze(-1), value=-1.0))
    if mode == "sum_abs":
        return _mean((weight * cross.abs()).sum(-1), valid)
    return _mean(_reduce_posture((weight * cross).sum(-1), mode), valid)


def posture_loss_phasor(yaw_rate: th.Tensor, dt: th.Tensor, amplitude: th.Tensor,
                        phase: th.Tensor, mode: str = "abs",
                        valid: th.Tensor | None = None) -> th.Tensor:
    """``posture_loss`` for the signed-sum modes via sum_i w_i sin(rel_i - theta) =
    R sin(phi - theta) (R, phi precomputed in the "hydro" key): one sine per sample."""
    signed_sum = amplitude * th.sin(th.addcmul(phase, yaw_rate, dt, value=-1.0))
    return _mean(_reduce_posture(signed_sum, mode), valid)


class _Constants(NamedTuple):
    """What ``HydroRegularizer._evaluate`` needs per (output kind, dtype, device, batch)."""

    prep: th.Tensor  # (9, size): hydro -> P^T
    prep_bias: th.Tensor  # (9, 1)
    to_d: th.Tensor  # (4, n): output -> the part of D^T that depends on it
    backward: th.Tensor  # (4, n): d loss / d D^T -> d loss / d output
    term_scale: th.Tensor  # (2,): (speed, posture) sums -> batch means
    weights: th.Tensor  # (2,): (speed_weight, gamma), gamma 0 without posture: terms -> loss


class _FusedLoss(th.autograd.Function):
    """The regularizer as one autograd node: ``forward`` evaluates the loss and its gradient
    with respect to the policy output in one pass (``HydroRegularizer._evaluate``)."""

    @staticmethod
    def forward(ctx: Any, output: th.Tensor, hydro: th.Tensor, valid: th.Tensor | None,
                reg: HydroRegularizer, kind: str, log: bool) -> th.Tensor:
        loss, terms, grad = reg._evaluate(output, hydro, kind, valid, with_grad=True)
        if log:
            reg._log.append(terms)
        ctx.save_for_backward(grad)
        return loss

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad_loss: th.Tensor) -> tuple[th.Tensor | None, ...]:
        (grad,) = ctx.saved_tensors
        return grad * grad_loss, None, None, None, None, None


class HydroRegularizer:
    """The regularizer of one model: the config, the action map and a log of its terms.

    The policy output x (B, n) commands u = c + x G (v_forward, v_lateral, yaw_rate): the
    Box action (G = diag(half range), c = centre), categorical probabilities (G = the grid,
    c = 0) or the command itself. All that needs no gradient is one matrix product with the
    "hydro" key, P = bias + M hydro^T (9, B), and D = P[:4] + (G' x^T) P[4:8] (4, B) is
    (u_linear - v_hat, phi - theta) with theta = yaw_rate dt (-theta for ``sum_abs``), so
    L_speed = |D[:3]|^2 / 3B and the posture term is R sin(phi - theta), R = P[8] (or the
    per-pedestrian w_i sin(rel_yaw_i - theta)). The gradient with respect to x is formed in
    the same pass, without recording a graph, and handed to autograd as one node: a handful
    of tensor operations per update, on contiguous rows, whatever the mode. ``valid`` (B,)
    bool keeps samples (recurrent padding): their columns of P are zeroed and the means are
    over the kept ones.
    """

    def __init__(self, config: HydroRegConfig, action_map: ActionMap) -> None:
        self.config = config
        self.action_map = action_map
        self.layout = config.layout
        self._constants: dict[tuple[str, th.dtype, th.device, int], _Constants] = {}
        self._log: list[th.Tensor] = []
        c, lay = config, self.layout
        self._posture = c.use_posture and c.gamma > 0.0
        self._squared = c.posture_mode == "squared"
        centrality = c.posture_weights == "centrality"
        self._amplitude, self._phase = lay.phasor("centrality" if centrality else "inverse")
        #: per pedestrian (``sum_abs``): slices of w_i and rel_yaw_i; None: the phasor
        self._per_pedestrian = ((lay.w_centrality if centrality else lay.w_inverse, lay.rel_yaw)
                                if c.posture_mode == "sum_abs" else None)

    def _const(self, kind: str, like: th.Tensor, n: int) -> _Constants:
        """Constant tensors of an output ``kind`` and a batch of ``n`` (cached)."""
        key = (kind, like.dtype, like.device, n)
        if key not in self._constants:
            self._constants[key] = self._build_constants(kind, like.dtype, like.device, n)
        return self._constants[key]

    def _build_constants(self, kind: str, dtype: th.dtype, device: th.device, n: int
                         ) -> _Constants:
        c, lay, am = self.config, self.layout, self.action_map
        f64 = {"dtype": th.float64}
        centre = th.zeros(3, **f64)
        if kind == "command":
            gain = th.eye(3, **f64)
        elif kind == "box":  # the affine map of ActionMap.box_to_velocity_torch
            centre = th.as_tensor(0.5 * (am.high + am.low))
            gain = th.diag(th.as_tensor(0.5 * (am.high - am.low)))
        else:  # "probs": ActionMap.expected_velocity_torch
            gain = th.as_tensor(am.grid)
        switches = th.tensor([float(c.use_trans), float(c.use_deform), float(c.use_rotate)],
                             **f64)
        prep = th.zeros(9, lay.size, **f64)
        # rows 0-2: (c_x, c_y, 0) - v_hat, v_hat = the enabled terms (Eq. 10), v_z = 0
        prep[:3, lay.terms] = -th.kron(switches[None], th.eye(3, **f64))
        bias = th.tensor([centre[0], centre[1], 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0], **f64)
        # row 3: phi - c_yaw dt (phasor) or -c_yaw dt; row 7: -dt (times G'_yaw x); row 8: R
        prep[3, lay.dt], prep[7, lay.dt] = -centre[2], -1.0
        if self._per_pedestrian is None:
            prep[3, self._phase], prep[8, self._amplitude] = 1.0, 1.0
        to_d = th.stack([gain[:, 0], gain[:, 1], th.zeros_like(gain[:, 0]), gain[:, 2]])
        gamma = c.gamma if self._posture else 0.0
        slope = 2.0 if self._squared else 1.0  # d|s|/ds = sign s, d s^2/ds = 2 s
        scale = th.tensor([2 * c.speed_weight / 3] * 3 + [slope * gamma], **f64) / n
        as_t = {"dtype": dtype, "device": device}
        return _Constants(
            prep=prep.to(**as_t), prep_bias=bias[:, None].to(**as_t), to_d=to_d.to(**as_t),
            backward=(scale[:, None] * to_d).to(**as_t),
            term_scale=th.tensor([1.0 / (3 * n), 1.0 / n], **as_t),
            weights=th.tensor([c.speed_weight, gamma], **as_t))

    def v_hat(self, hydro: th.Tensor) -> th.Tensor:
        """(B, 3) sum of the enabled Helmholtz terms (Eq. 10)."""
        return -(hydro @ self._const("command", hydro, 1).prep[:3].T)

    def _evaluate(self, output: th.Tensor, hydro: th.Tensor, kind: str,
                  valid: th.Tensor | None, with_grad: bool
                  ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """(loss, the (2,) means of L_speed and L_posture, d loss / d output or None)."""
        batch = output.shape[0]
        k = self._const(kind, output, 1 if valid is not None else batch)
        p = th.addmm(k.prep_bias, k.prep, hydro.t())
        if valid is not None:
            keep = valid.to(p.dtype)
            p.mul_(keep)
            inv_n = 1.0 / keep.sum()
        offset, factor, amplitude = p.split_with_sizes((4, 4, 1))
        d = th.addcmul(offset, th.mm(k.to_d, output.t()), factor)
        diff, angle = d.view(-1).split_with_sizes((3 * batch, batch))
        speed = th.dot(diff, diff)
        if self._posture:
            if self._per_pedestrian is not None:  # (K, B) weights and angles
                w, rel = self._per_pedestrian
                amplitude = hydro[:, w].T if valid is None else hydro[:, w].T * keep
                angle = th.add(hydro[:, rel].T, angle)
            # R (cos, sin) of phi - theta: the signed term s and d s / d (phi - theta)
            ds_dangle, signed = th.view_as_real(th.polar(amplitude, angle)).unbind(-1)
            slope = signed if self._squared else signed.sign()
            posture = th.sum(slope * signed)  # sum s^2 or sum |s|
        else:
            posture = th.zeros((), dtype=p.dtype, device=p.device)
        terms = th.stack((speed, posture)).mul_(k.term_scale)
        if valid is not None:
            terms.mul_(inv_n)
        loss = th.dot(terms, k.weights)
        if not with_grad:
            return loss, terms, None
        if self._posture:  # d posture / d (phi - theta) per sample, into D's last row
            if self._per_pedestrian is None:
                th.mul(slope, ds_dangle, out=d[3:])
            else:
                th.sum(slope * ds_dangle, 0, keepdim=True, out=d[3:])
        grad = th.mm(d.mul_(factor).t(), k.backward)
        return loss, terms, grad if valid is None else grad.mul_(inv_n)

    def losses(self, output: th.Tensor, hydro: th.Tensor, kind: str = "command",
               valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """speed_weight * L_speed + gamma * L_posture (Eq. 11 minus L_actor), a scalar.

        ``output`` (B, n) is what the policy produces, of ``kind`` "command" (v_forward,
        v_lateral, yaw_rate), "box" (an action in [-1, 1]^3) or "probs" (categorical
        probabilities over the action grid); ``hydro`` (B, size) the "hydro" key; ``valid``
        (B,) bool selects samples (padding of recurrent batches); ``log`` adds the two terms
        to what ``flush`` reports. Equal to ``speed_loss`` + ``posture_loss`` of the command
        (tested), value and gradient.
        """
        if output.requires_grad and th.is_grad_enabled():
            return _FusedLoss.apply(output, hydro, valid, self, kind, log)
        loss, terms, _ = self._evaluate(output, hydro, kind, valid, with_grad=False)
        if log:
            self._log.append(terms)
        return loss

    def command_losses(self, command: th.Tensor, hydro: th.Tensor,
                       valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """``losses`` for a (B, 3) command (v_forward, v_lateral, yaw_rate)."""
        return self.losses(command, hydro, "command", valid, log)

    # --- entry points for the algorithms ----------------------------------------------------
    def from_box_action(self, action: th.Tensor, obs: dict[str, th.Tensor],
                        valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for a continuous actor output in [-1, 1]^3 (SAC, TQC, TD3, DDPG, PPO mean)."""
        return self.losses(action, obs[HYDRO_KEY], "box", valid, log)

    def from_probs(self, probs: th.Tensor, obs: dict[str, th.Tensor],
                   valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for the expected command under categorical action probabilities."""
        return self.losses(probs, obs[HYDRO_KEY], "probs", valid, log)

    def from_logits(self, logits: th.Tensor, obs: dict[str, th.Tensor],
                    valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for a categorical policy given by its logits (PPO-family, Discrete)."""
        return self.from_probs(th.softmax(logits, -1), obs, valid, log)

    def from_q_values(self, q_values: th.Tensor, obs: dict[str, th.Tensor]) -> th.Tensor:
        """Loss for the DQN-family policy softmax(Q / tau) over all actions, (B, n) Q."""
        tau = self.config.softmax_temperature
        return self.from_logits(q_values if tau == 1.0 else q_values / tau, obs)

    def flush(self, logger: Any) -> None:
        """Record the mean of each term since the last flush to the SB3 logger."""
        if not self._log:
            return
        log = self._log
        speed, posture = (log[0] if len(log) == 1 else th.stack(log).mean(0)).tolist()
        self._log.clear()
        logger.record("train/hydro_speed_loss", speed)
        logger.record("train/hydro_posture_loss", posture)
