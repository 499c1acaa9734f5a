"""How large each Helmholtz term of the speed regularizer's target is along a policy's own
rollouts (Eq. 10, Eq. 12), and so what v_hat becomes when Table II switches a term off.

The "hydro" key of every observation carries v_Trans, v_Deform and v_Rotate separately
(``hydro_obs``); a ``RecordingAgent`` keeps them while ``evaluation.evaluate`` plays the
episodes, and ``term_speeds`` turns them into speeds, m/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.evaluation import Agent, evaluate
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroObsLayout
from hydro_nav_policy.hydrodynamics import TERMS
from hydro_nav_policy.splits import ScenarioSpec

#: v_hat with every term, and with each switched off in turn (Table II's speed ablations)
VARIANTS: dict[str, tuple[str, ...]] = {
    "v_hat": TERMS,
    **{f"v_hat without {t}": tuple(k for k in TERMS if k != t) for t in TERMS},
}


def term_speeds(hydro: np.ndarray, layout: HydroObsLayout) -> dict[str, np.ndarray]:
    """Per row of ``hydro`` (steps, layout.size): the speed of each term (``v_trans``, ...)
    and of each ``VARIANTS`` sum, m/s."""
    hydro = np.asarray(hydro, dtype=np.float64)
    if hydro.ndim != 2 or hydro.shape[1] != layout.size:
        raise ValueError(f"hydro must be (steps, {layout.size}), got {hydro.shape}")
    terms = hydro[:, layout.terms].reshape(-1, len(TERMS), 3)
    out = {f"v_{t}": np.linalg.norm(terms[:, i], axis=-1) for i, t in enumerate(TERMS)}
    for name, kept in VARIANTS.items():
        summed = terms[:, [TERMS.index(t) for t in kept]].sum(axis=1)
        out[name] = np.linalg.norm(summed, axis=-1)
    return out


class RecordingAgent:
    """``agent``, keeping the "hydro" key of every observation it acts on (``hydro``)."""

    def __init__(self, agent: Agent) -> None:
        self.agent, self.name = agent, agent.name
        self.hydro: list[np.ndarray] = []

    def reset(self, spec: ScenarioSpec) -> None:
        self.agent.reset(spec)

    def act(self, obs: dict[str, np.ndarray], env: HydroCrowdNavEnv) -> Any:
        self.hydro.append(np.array(obs[HYDRO_KEY], dtype=np.float64))
        return self.agent.act(obs, env)


def speed_summary(speeds: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Mean, median and 95th percentile of each speed series, m/s."""
    return {
        name: {
            "mean": float(np.mean(v)),
            "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)),
        }
        for name, v in speeds.items()
    }


def measure_term_speeds(
    agent: Agent, env_config: EnvConfig, specs: Sequence[ScenarioSpec], progress: bool = True
) -> tuple[dict[str, dict[str, float]], list[dict]]:
    """``speed_summary`` of the terms along ``agent``'s episodes on ``specs``, and the
    episodes' metric rows (``evaluate``)."""
    recorder = RecordingAgent(agent)
    rows = evaluate(recorder, env_config, specs, progress)
    layout = env_config.regularization.layout
    return speed_summary(term_speeds(np.stack(recorder.hydro), layout)), rows


def summary_table(speeds: dict[str, dict[str, float]]) -> str:
    """A Markdown table of ``speed_summary``: one row per term or v_hat variant."""
    lines = ["| speed, m/s | mean | median | 95th percentile |", "|---|---|---|---|"]
    for name, s in speeds.items():
        lines.append(f"| {name} | {s['mean']:.3f} | {s['median']:.3f} | {s['p95']:.3f} |")
    return "\n".join(lines)
