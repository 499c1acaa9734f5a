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
from hydro_nav_policy.hydrodynamics import TERMS, combine_terms
from hydro_nav_policy.splits import ScenarioSpec

#: v_hat with every term, and with each switched off in turn (Table II's speed ablations)
VARIANTS: dict[str, tuple[str, ...]] = {
    "v_hat": TERMS,
    **{f"v_hat without {t}": tuple(k for k in TERMS if k != t) for t in TERMS},
}


def term_speeds(terms: np.ndarray) -> dict[str, np.ndarray]:
    """Per row of ``terms`` (steps, 9: v_Trans, v_Deform, v_Rotate, the "hydro" key's
    ``HydroObsLayout.terms``): the speed of each term (``v_trans``, ...) and of each
    ``VARIANTS`` sum (``hydrodynamics.combine_terms``, as the ablations sum them), m/s."""
    terms = np.asarray(terms, dtype=np.float64)
    if terms.ndim != 2 or terms.shape[1] != 3 * len(TERMS):
        raise ValueError(f"terms must be (steps, {3 * len(TERMS)}), got {terms.shape}")
    parts = terms.reshape(-1, len(TERMS), 3).transpose(1, 0, 2)
    out = {f"v_{t}": np.linalg.norm(v, axis=-1) for t, v in zip(TERMS, parts)}
    for name, kept in VARIANTS.items():
        out[name] = np.linalg.norm(combine_terms(*parts, terms=kept), axis=-1)
    return out


class RecordingAgent:
    """``agent``, keeping the Helmholtz terms of the "hydro" key (``layout.terms``) of every
    observation it acts on (``terms``); a model agent's ``model`` stays visible, so that
    ``evaluate`` still checks its spaces against the env's."""

    def __init__(self, agent: Agent, layout: HydroObsLayout) -> None:
        self.agent, self.name, self.layout = agent, agent.name, layout
        if hasattr(agent, "model"):
            self.model = agent.model
        self.terms: list[np.ndarray] = []

    def reset(self, spec: ScenarioSpec) -> None:
        self.agent.reset(spec)

    def act(self, obs: dict[str, np.ndarray], env: HydroCrowdNavEnv) -> Any:
        self.terms.append(np.array(obs[HYDRO_KEY][self.layout.terms], dtype=np.float64))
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
    recorder = RecordingAgent(agent, env_config.regularization.layout)
    rows = evaluate(recorder, env_config, specs, progress)
    return speed_summary(term_speeds(np.stack(recorder.terms))), rows


def summary_table(speeds: dict[str, dict[str, float]]) -> str:
    """A Markdown table of ``speed_summary``: one row per term or v_hat variant."""
    lines = ["| speed, m/s | mean | median | 95th percentile |", "|---|---|---|---|"]
    for name, s in speeds.items():
        lines.append(f"| {name} | {s['mean']:.3f} | {s['median']:.3f} | {s['p95']:.3f} |")
    return "\n".join(lines)
