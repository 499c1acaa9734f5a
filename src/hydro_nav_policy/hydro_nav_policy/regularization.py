"""Hydrodynamics Regularization losses (paper Sec. III-C, Eq. 11-13), torch.

``Loss = L_actor + L_speed + L_posture`` (Eq. 11). The per-step inputs come from the "hydro"
observation key (``hydro_obs.HydroObsLayout``); the commanded velocity comes from the policy's
output through ``actions.ActionMap`` (differentiable). Everything the algorithms add to their
``train()`` goes through ``HydroRegularizer``: the shared math lives here only.
``speed_loss``, ``posture_loss`` and ``posture_loss_phasor`` are the equations term by term;
``HydroRegularizer`` evaluates the same sums fused, with their gradient, in one compiled pass
over the batch (``_fused_pass``, numba) and hands autograd one dot product per update (the
tests hold it to the term-by-term forms, value and gradient).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from numba import njit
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
    return (
        HydroRegConfig.from_dict(data.get("regularization") or {}),
        ActionMap.from_dict(data.get("actions") or {}),
    )


def speed_loss(velocity: th.Tensor, v_hat: th.Tensor, valid: th.Tensor | None = None) -> th.Tensor:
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


def posture_loss(
    yaw_rate: th.Tensor,
    dt: th.Tensor,
    rel_yaw: th.Tensor,
    weight: th.Tensor,
    mode: str = "abs",
    valid: th.Tensor | None = None,
) -> th.Tensor:
    """L_posture / gamma = sum_i w_i (o_a x o_i) (Eq. 13), magnitude per ``mode``, batch mean.

    o_a is the agent's orientation after turning theta = yaw_rate * dt, so
    o_a x o_i = sin(rel_yaw_i - theta). ``weight`` (B, K) is w_i, 0 on padding.
    """
    cross = th.sin(th.addcmul(rel_yaw, yaw_rate.unsqueeze(-1), dt.unsqueeze(-1), value=-1.0))
    if mode == "sum_abs":
        return _mean((weight * cross.abs()).sum(-1), valid)
    return _mean(_reduce_posture((weight * cross).sum(-1), mode), valid)


def posture_loss_phasor(
    yaw_rate: th.Tensor,
    dt: th.Tensor,
    amplitude: th.Tensor,
    phase: th.Tensor,
    mode: str = "abs",
    valid: th.Tensor | None = None,
) -> th.Tensor:
    """``posture_loss`` for the signed-sum modes via sum_i w_i sin(rel_i - theta) =
    R sin(phi - theta) (R, phi precomputed in the "hydro" key): one sine per sample."""
    signed_sum = amplitude * th.sin(th.addcmul(phase, yaw_rate, dt, value=-1.0))
    return _mean(_reduce_posture(signed_sum, mode), valid)


#: ``_fused_pass`` posture modes: no posture term, then POSTURE_MODES in order
_NO_POSTURE, _ABS, _SQUARED, _SUM_ABS = range(4)


@njit(cache=True)
def _masked_softmax(x: np.ndarray, masks: np.ndarray, inv_temperature: float) -> np.ndarray:
    """softmax(x / tau) of each row (B, n), the actions where ``masks`` (B, n) is 0 forbidden
    (probability 0, as sb3_contrib's MaskableCategorical makes them with a logit of -1e8;
    an empty ``masks`` allows all)."""
    batch, n = x.shape
    out = np.zeros((batch, n))
    for b in range(batch):
        top = -np.inf
        for j in range(n):
            if masks.shape[0] == 0 or masks[b, j] != 0:
                top = max(top, x[b, j] * inv_temperature)
        if top == -np.inf:  # all forbidden: every logit is -1e8, so uniform
            out[b] = 1.0 / n
            continue
        total = 0.0
        for j in range(n):
            if masks.shape[0] == 0 or masks[b, j] != 0:
                out[b, j] = math.exp(x[b, j] * inv_temperature - top)
                total += out[b, j]
        out[b] /= total
    return out


@njit(cache=True)
def _fused_pass(
    x: np.ndarray,
    a: np.ndarray,
    hydro: np.ndarray,
    valid: np.ndarray,
    gain: np.ndarray,
    centre: np.ndarray,
    switches: np.ndarray,
    columns: np.ndarray,
    weights: np.ndarray,
    with_grad: bool,
) -> tuple[float, float, float, np.ndarray, float]:
    """L_speed (Eq. 12) and L_posture (Eq. 13) of a batch, and their gradient, in one loop.

    ``x`` (B, n) is the policy output; ``a`` (B, n) is x, or with ``softmax`` set
    softmax(x / tau); a commands u = centre + a gain (v_forward, v_lateral, yaw_rate).
    ``valid`` (B,) bool keeps samples (empty: all). ``columns`` = (dt, R, phi, first w_i,
    first rel_yaw_i) in the "hydro" key, K, the posture mode and ``softmax``; ``weights`` =
    (speed_weight, gamma, 1 / tau). Returns (loss, mean L_speed, mean L_posture, d loss / d x
    flattened (B n,), x . d loss / d x), summed in float64.
    """
    batch, n = x.shape
    dt_col, amp_col, phase_col, w_col, rel_col, k, mode, softmax = columns
    speed_weight, gamma, inv_temperature = weights
    du = np.zeros((batch, 4))  # d (the summed terms) / d u and, softmax, sum_j a_j d / d a_j
    speed, posture, kept = 0.0, 0.0, 0
    for b in range(batch):
        if len(valid) and not valid[b]:
            continue
        kept += 1
        u0, u1, u2 = centre[0], centre[1], centre[2]
        for j in range(n):
            u0 += a[b, j] * gain[j, 0]
            u1 += a[b, j] * gain[j, 1]
            u2 += a[b, j] * gain[j, 2]
        # (u_linear, 0) - v_hat, v_hat = the enabled Helmholtz terms (Eq. 10)
        e0 = u0 - (
            switches[0] * hydro[b, 0] + switches[1] * hydro[b, 3] + switches[2] * hydro[b, 6]
        )
        e1 = u1 - (
            switches[0] * hydro[b, 1] + switches[1] * hydro[b, 4] + switches[2] * hydro[b, 7]
        )
        e2 = -(switches[0] * hydro[b, 2] + switches[1] * hydro[b, 5] + switches[2] * hydro[b, 8])
        speed += e0 * e0 + e1 * e1 + e2 * e2
        dt = hydro[b, dt_col]
        theta = u2 * dt  # the agent's turn: o_a x o_i = sin(rel_yaw_i - theta)
        ds_dtheta = 0.0
        if mode == _SUM_ABS:
            for i in range(k):
                w = hydro[b, w_col + i]
                angle = hydro[b, rel_col + i] - theta
                s = w * math.sin(angle)
                posture += abs(s)
                ds_dtheta -= np.sign(s) * w * math.cos(angle)
        elif mode != _NO_POSTURE:  # sum_i w_i sin(rel_yaw_i - theta) = R sin(phi - theta)
            r = hydro[b, amp_col]
            angle = hydro[b, phase_col] - theta
            s = r * math.sin(angle)
            if mode == _ABS:
                posture += abs(s)
                ds_dtheta = -np.sign(s) * r * math.cos(angle)
            else:
                posture += s * s
                ds_dtheta = -2.0 * s * r * math.cos(angle)
        du[b, 0] = 2.0 * speed_weight / 3.0 * e0
        du[b, 1] = 2.0 * speed_weight / 3.0 * e1
        du[b, 2] = gamma * ds_dtheta * dt
        # softmax: sum_j a_j (G_j . du) = (u - centre) . du
        du[b, 3] = (
            (u0 - centre[0]) * du[b, 0] + (u1 - centre[1]) * du[b, 1] + (u2 - centre[2]) * du[b, 2]
        )
    grad = np.zeros(batch * n, x.dtype)
    if kept == 0:  # nothing selected: no term, no gradient
        return 0.0, 0.0, 0.0, grad, 0.0
    speed /= 3.0 * kept
    posture /= kept
    x_dot_grad = 0.0
    if with_grad:
        du /= kept
        for b in range(batch):
            for j in range(n):
                g = gain[j, 0] * du[b, 0] + gain[j, 1] * du[b, 1] + gain[j, 2] * du[b, 2]
                if softmax:  # d a_j / d x_i = a_j (delta_ij - a_i) / tau
                    g = a[b, j] * (g - du[b, 3]) * inv_temperature
                grad[b * n + j] = g
                x_dot_grad += x[b, j] * grad[b * n + j]
    return speed_weight * speed + gamma * posture, speed, posture, grad, x_dot_grad


class HydroRegularizer:
    """The regularizer of one model: the config, the action map and a log of its terms.

    The policy output a (B, n) commands u = c + a G (v_forward, v_lateral, yaw_rate): the
    Box action (G = diag(half range), c = centre), categorical probabilities (G = the grid,
    c = 0; from logits or Q-values through a softmax) or the command itself.
    ``_fused_pass`` forms L_speed and L_posture of the batch and their gradient with respect
    to the output in one compiled loop over the samples: a batch is a few hundred numbers,
    so a chain of small tensor operations costs its per-operation overhead many times over.
    The result enters autograd as g . x + (loss - g . x), g that gradient, detached: one
    native dot product whose value is the loss and whose gradient is g, no Python backward
    (the term is first-order: its graph is linear in x). ``valid`` (B,) bool keeps samples
    (recurrent padding): the means are over the kept ones.
    """

    def __init__(self, config: HydroRegConfig, action_map: ActionMap) -> None:
        self.config = config
        self.action_map = action_map
        self.layout = lay = config.layout
        self._log: list[tuple[float, float]] = []
        c, am = config, action_map
        self._switches = np.array([c.use_trans, c.use_deform, c.use_rotate], dtype=np.float64)
        centrality = c.posture_weights == "centrality"
        amplitude, phase = lay.phasor("centrality" if centrality else "inverse")
        weights = lay.w_centrality if centrality else lay.w_inverse
        posture = c.use_posture and c.gamma > 0.0
        mode = POSTURE_MODES.index(c.posture_mode) + 1 if posture else _NO_POSTURE
        gamma = c.gamma if posture else 0.0
        grid, zero = np.ascontiguousarray(am.grid), np.zeros(3)
        #: output kind -> (G, c, softmax, tau) of u = c + a G
        maps = {
            "command": (np.eye(3), zero, False, 1.0),
            "box": (np.diag(0.5 * (am.high - am.low)), 0.5 * (am.high + am.low), False, 1.0),
            "probs": (grid, zero, False, 1.0),
            "logits": (grid, zero, True, 1.0),
            "q_values": (grid, zero, True, c.softmax_temperature),
        }
        #: output kind -> the arguments of ``_fused_pass`` after the tensors
        self._kinds = {
            kind: (
                gain,
                centre,
                self._switches,
                np.array(
                    [
                        lay.dt,
                        amplitude,
                        phase,
                        weights.start,
                        lay.rel_yaw.start,
                        lay.k,
                        mode,
                        softmax,
                    ],
                    dtype=np.int64,
                ),
                np.array([c.speed_weight, gamma, 1.0 / tau]),
            )
            for kind, (gain, centre, softmax, tau) in maps.items()
        }
        #: output kind -> tau, for the kinds that are logits
        self._temperature = {kind: tau for kind, (*_, softmax, tau) in maps.items() if softmax}
        self._all = np.zeros(0, dtype=np.bool_)  # no valid selection
        self._no_mask = np.zeros((0, 0), dtype=np.float32)  # every action allowed

    def v_hat(self, hydro: th.Tensor) -> th.Tensor:
        """(B, 3) sum of the enabled Helmholtz terms (Eq. 10)."""
        terms = hydro[..., self.layout.terms].unflatten(-1, (3, 3))
        return th.einsum("...tc,t->...c", terms, th.as_tensor(self._switches, dtype=hydro.dtype))

    def losses(
        self,
        output: th.Tensor,
        hydro: th.Tensor,
        kind: str = "command",
        valid: th.Tensor | None = None,
        log: bool = True,
        action_masks: th.Tensor | None = None,
    ) -> th.Tensor:
        """speed_weight * L_speed + gamma * L_posture (Eq. 11 minus L_actor), a scalar.

        ``output`` (B, n) is what the policy produces, of ``kind`` "command" (v_forward,
        v_lateral, yaw_rate), "box" (an action in [-1, 1]^3), "probs" (categorical
        probabilities over the action grid), "logits" (their logits; ``action_masks`` (B, n),
        0 where an action is forbidden) or "q_values" (the policy softmax(Q / tau));
        ``hydro`` (B, size) the "hydro" key; ``valid`` (B,) bool selects samples (padding of
        recurrent batches); ``log`` adds the two terms to what ``flush`` reports. Equal to
        ``speed_loss`` + ``posture_loss`` of the command (tested), value and gradient.
        """
        x = output.numpy(force=True)
        tau = self._temperature.get(kind)
        with_grad = output.requires_grad and th.is_grad_enabled()
        loss, speed, posture, grad, x_dot_grad = _fused_pass(
            x,
            x if tau is None else _masked_softmax(x, self._no_mask if action_masks is None
                                                  else action_masks.numpy(force=True), 1.0 / tau),
            hydro.numpy(force=True),
            self._all if valid is None else valid.numpy(force=True),
            *self._kinds[kind],
            with_grad,
        )
        if log:
            self._log.append((speed, posture))
        if not with_grad:
            return th.tensor(loss, dtype=output.dtype, device=output.device)
        g = th.from_numpy(grad).to(output.device)
        return th.dot(output.reshape(-1), g).add(loss - x_dot_grad)

    def command_losses(
        self, command: th.Tensor, hydro: th.Tensor, valid: th.Tensor | None = None, log: bool = True
    ) -> th.Tensor:
        """``losses`` for a (B, 3) command (v_forward, v_lateral, yaw_rate)."""
        return self.losses(command, hydro, "command", valid, log)

    # --- entry points for the algorithms ----------------------------------------------------
    def from_box_action(
        self,
        action: th.Tensor,
        obs: dict[str, th.Tensor],
        valid: th.Tensor | None = None,
        log: bool = True,
    ) -> th.Tensor:
        """Loss for a continuous actor output in [-1, 1]^3 (SAC, TQC, TD3, DDPG, PPO mean)."""
        return self.losses(action, obs[HYDRO_KEY], "box", valid, log)

    def from_probs(
        self,
        probs: th.Tensor,
        obs: dict[str, th.Tensor],
        valid: th.Tensor | None = None,
        log: bool = True,
    ) -> th.Tensor:
        """Loss for the expected command under categorical action probabilities."""
        return self.losses(probs, obs[HYDRO_KEY], "probs", valid, log)

    def from_logits(
        self,
        logits: th.Tensor,
        obs: dict[str, th.Tensor],
        valid: th.Tensor | None = None,
        log: bool = True,
        action_masks: th.Tensor | None = None,
    ) -> th.Tensor:
        """Loss for a categorical policy given by its logits (PPO-family, Discrete), the
        actions where ``action_masks`` is 0 forbidden (MaskablePPO)."""
        return self.losses(logits, obs[HYDRO_KEY], "logits", valid, log, action_masks)

    def from_q_values(self, q_values: th.Tensor, obs: dict[str, th.Tensor]) -> th.Tensor:
        """Loss for the DQN-family policy softmax(Q / tau) over all actions, (B, n) Q."""
        return self.losses(q_values, obs[HYDRO_KEY], "q_values")

    def flush(self, logger: Any) -> None:
        """Record the mean of each term since the last flush to the SB3 logger."""
        if not self._log:
            return
        n = len(self._log)
        speed, posture = (sum(term) / n for term in zip(*self._log, strict=True))
        self._log.clear()
        logger.record("train/hydro_speed_loss", speed)
        logger.record("train/hydro_posture_loss", posture)
