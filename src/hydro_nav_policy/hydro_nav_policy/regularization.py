"""Hydrodynamics Regularization losses (paper Sec. III-C, Eq. 11-13), torch.

``Loss = L_actor + L_speed + L_posture`` (Eq. 11). The per-step inputs come from the "hydro"
observation key (``hydro_obs.HydroObsLayout``); the commanded velocity comes from the policy's
output through ``actions.ActionMap`` (differentiable). Everything the algorithms add to their
``train()`` goes through ``HydroRegularizer``: the shared math lives here only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import torch as th
import yaml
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


class HydroRegularizer:
    """The regularizer of one model: the config, the action map and a log of its terms."""

    def __init__(self, config: HydroRegConfig, action_map: ActionMap) -> None:
        self.config = config
        self.action_map = action_map
        self.layout = config.layout
        self._constants: dict[tuple[th.dtype, th.device], dict[str, th.Tensor]] = {}
        self._log: list[tuple[th.Tensor, th.Tensor]] = []

    def _const(self, like: th.Tensor) -> dict[str, th.Tensor]:
        """Constant tensors (cached per dtype and device)."""
        key = (like.dtype, like.device)
        if key not in self._constants:
            c = self.config
            switches = th.tensor([float(c.use_trans), float(c.use_deform), float(c.use_rotate)])
            as_t = {"dtype": like.dtype, "device": like.device}
            self._constants[key] = {
                # v_hat = terms (B, 9) @ (switches kron I_3) (9, 3)
                "terms_to_v_hat": th.kron(switches[:, None], th.eye(3)).to(**as_t),
                # (v_forward, v_lateral, yaw_rate) -> linear velocity (v_x, v_y, v_z = 0)
                "linear": th.tensor([1.0, 1.0, 0.0], **as_t),
            }
        return self._constants[key]

    def v_hat(self, hydro: th.Tensor) -> th.Tensor:
        """(B, 3) sum of the enabled Helmholtz terms (Eq. 10)."""
        return hydro[..., self.layout.terms] @ self._const(hydro)["terms_to_v_hat"]

    def posture_weights(self, hydro: th.Tensor) -> th.Tensor:
        """(B, K) w_i = 1 / d_i (Eq. 13) or c_i / d_i, 0 on padding (precomputed in the key)."""
        lay = self.layout
        return hydro[..., lay.w_centrality if self.config.posture_weights == "centrality"
                     else lay.w_inverse]

    def losses(self, linear: th.Tensor, yaw_rate: th.Tensor, hydro: th.Tensor,
               valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """speed_weight * L_speed + gamma * L_posture (Eq. 11 minus L_actor), a scalar.

        ``linear`` (B, 3) = (v_x, v_y, 0) and ``yaw_rate`` (B,) are what the policy commands;
        ``valid`` (B,) bool selects samples (padding of recurrent batches); ``log`` adds the
        two terms to what ``flush`` reports.
        """
        c = self.config
        speed = speed_loss(linear, self.v_hat(hydro), valid)
        total = speed if c.speed_weight == 1.0 else c.speed_weight * speed
        if c.use_posture and c.gamma > 0.0:
            lay = self.layout
            dt = hydro[..., lay.dt]
            if c.posture_mode == "sum_abs":
                posture = posture_loss(yaw_rate, dt, hydro[..., lay.rel_yaw],
                                       self.posture_weights(hydro), c.posture_mode, valid)
            else:
                amp, phase = lay.phasor("centrality" if c.posture_weights == "centrality"
                                        else "inverse")
                posture = posture_loss_phasor(yaw_rate, dt, hydro[..., amp], hydro[..., phase],
                                              c.posture_mode, valid)
            total = th.add(total, posture, alpha=c.gamma)
        else:
            posture = th.zeros((), dtype=linear.dtype, device=linear.device)
        if log:
            self._log.append((speed.detach(), posture.detach()))
        return total

    def command_losses(self, command: th.Tensor, hydro: th.Tensor,
                       valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """``losses`` for a (B, 3) command (v_forward, v_lateral, yaw_rate)."""
        linear = command * self._const(command)["linear"]
        return self.losses(linear, command[..., 2], hydro, valid, log)

    # --- entry points for the algorithms ----------------------------------------------------
    def from_box_action(self, action: th.Tensor, obs: dict[str, th.Tensor],
                        valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for a continuous actor output in [-1, 1]^3 (SAC, TQC, TD3, DDPG, PPO mean)."""
        command = self.action_map.box_to_velocity_torch(action)
        return self.command_losses(command, obs[HYDRO_KEY], valid, log)

    def from_probs(self, probs: th.Tensor, obs: dict[str, th.Tensor],
                   valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for the expected command under categorical action probabilities."""
        command = self.action_map.expected_velocity_torch(probs)
        return self.command_losses(command, obs[HYDRO_KEY], valid, log)

    def from_logits(self, logits: th.Tensor, obs: dict[str, th.Tensor],
                    valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for a categorical policy given by its logits (PPO-family, Discrete)."""
        return self.from_probs(th.softmax(logits, -1), obs, valid, log)

    def from_q_values(self, q_values: th.Tensor, obs: dict[str, th.Tensor]) -> th.Tensor:
        """Loss for the DQN-family policy softmax(Q / tau) over all actions, (B, n) Q."""
        return self.from_logits(q_values / self.config.softmax_temperature, obs)

    def flush(self, logger: Any) -> None:
        """Record the mean of each term since the last flush to the SB3 logger."""
        if not self._log:
            return
        speed, posture = th.tensor(self._log).mean(0).tolist()
        self._log.clear()
        logger.record("train/hydro_speed_loss", speed)
        logger.record("train/hydro_posture_loss", posture)
