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

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroObsLayout
from hydro_nav_policy.hydrodynamics import ROTATE_SIGNS, STRATEGIES

MIN_DISTANCE = 0.1  # m, floor of d_i in Eq. 13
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


def speed_loss(velocity: th.Tensor, v_hat: th.Tensor) -> th.Tensor:
    """Per-sample L_speed = ||v - v_hat||^2 / 3 (Eq. 12), (B,).

    ``velocity`` is the commanded (v_forward, v_lateral, ...) of which the first two components
    are the planar velocity; its z component is 0 (a ground robot). ``v_hat`` (B, 3) is a target.
    """
    v_hat = v_hat.detach()
    planar = (velocity[..., :2] - v_hat[..., :2]).square().sum(-1)
    return (planar + v_hat[..., 2].square()) / 3.0


def posture_loss(yaw_rate: th.Tensor, dt: th.Tensor, rel_yaw: th.Tensor, weight: th.Tensor,
                 mode: str = "abs") -> th.Tensor:
    """Per-sample sum_i w_i (o_a x o_i) (Eq. 13) with its magnitude taken per ``mode``, (B,).

    o_a is the agent's orientation after turning yaw_rate * dt, so
    o_a x o_i = sin(rel_yaw_i - yaw_rate * dt). ``weight`` (B, K) is 0 on padding.
    """
    cross = th.sin(rel_yaw - (yaw_rate * dt).unsqueeze(-1))
    if mode == "sum_abs":
        return (weight * cross.abs()).sum(-1)
    total = (weight * cross).sum(-1)
    if mode == "abs":
        return total.abs()
    if mode == "squared":
        return total.square()
    raise ValueError(f"posture_mode must be one of {POSTURE_MODES}, got {mode!r}")


def _masked_mean(x: th.Tensor, valid: th.Tensor | None) -> th.Tensor:
    return x.mean() if valid is None else x[valid].mean()


class HydroRegularizer:
    """The regularizer of one model: the config, the action map and a log of its terms."""

    def __init__(self, config: HydroRegConfig, action_map: ActionMap) -> None:
        self.config = config
        self.action_map = action_map
        self.layout = config.layout
        self._term_weights: th.Tensor | None = None
        self._log: list[th.Tensor] = []

    def v_hat(self, hydro: th.Tensor) -> th.Tensor:
        """(B, 3) sum of the enabled Helmholtz terms (Eq. 10), stop-gradient."""
        c = self.config
        if self._term_weights is None or self._term_weights.device != hydro.device:
            self._term_weights = th.tensor(
                [float(c.use_trans), float(c.use_deform), float(c.use_rotate)],
                dtype=hydro.dtype, device=hydro.device,
            )
        terms = hydro[..., self.layout.terms].detach().unflatten(-1, (3, 3))
        return (self._term_weights.unsqueeze(-1) * terms).sum(-2)

    def posture_weights(self, hydro: th.Tensor) -> th.Tensor:
        """(B, K) w_i: mask / d_i, times the centrality c_i if configured.

        d_i is floored at ``MIN_DISTANCE`` so that overlapping bodies and the all-zero padding
        of recurrent batches give finite weights (0 where the mask is 0).
        """
        lay = self.layout
        w = hydro[..., lay.mask] / hydro[..., lay.distance].clamp_min(MIN_DISTANCE)
        if self.config.posture_weights == "centrality":
            w = w * hydro[..., lay.centrality]
        return w.detach()

    def losses(self, velocity: th.Tensor, hydro: th.Tensor,
               valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """speed_weight * L_speed + gamma * L_posture (Eq. 11 minus L_actor), a scalar.

        ``velocity`` (B, 3) = (v_forward, v_lateral, yaw_rate) commanded by the policy;
        ``valid`` (B,) bool selects samples (padding of recurrent batches); ``log`` adds the
        two terms to what ``flush`` reports.
        """
        c = self.config
        speed = c.speed_weight * _masked_mean(speed_loss(velocity, self.v_hat(hydro)), valid)
        if c.use_posture and c.gamma > 0.0:
            lay = self.layout
            per_sample = posture_loss(velocity[..., 2], hydro[..., lay.dt].detach(),
                                      hydro[..., lay.rel_yaw].detach(),
                                      self.posture_weights(hydro), c.posture_mode)
            posture = c.gamma * _masked_mean(per_sample, valid)
        else:
            posture = th.zeros((), dtype=velocity.dtype, device=velocity.device)
        if log:
            self._log.append(th.stack([speed.detach(), posture.detach()]))
        return speed + posture

    # --- entry points for the algorithms ----------------------------------------------------
    def from_box_action(self, action: th.Tensor, obs: dict[str, th.Tensor],
                        valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for a continuous actor output in [-1, 1]^3 (SAC, TQC, TD3, DDPG, PPO mean)."""
        velocity = self.action_map.box_to_velocity_torch(action)
        return self.losses(velocity, obs[HYDRO_KEY], valid, log)

    def from_probs(self, probs: th.Tensor, obs: dict[str, th.Tensor],
                   valid: th.Tensor | None = None, log: bool = True) -> th.Tensor:
        """Loss for the expected command under categorical action probabilities."""
        velocity = self.action_map.expected_velocity_torch(probs)
        return self.losses(velocity, obs[HYDRO_KEY], valid, log)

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
        speed, posture = th.stack(self._log).mean(0).tolist()
        self._log.clear()
        logger.record("train/hydro_speed_loss", speed)
        logger.record("train/hydro_posture_loss", posture)
