"""Navigation metrics of episodes, shared by ``evaluate.py`` (in-process) and bag evaluation.

The paper's metrics (Sec. IV-C): SR, the share of episodes that reach the goal; AR, the mean
undiscounted return (Eq. 2 rewards); TS, the mean number of time steps of an episode: here
decisions (control periods), and ``TS_s`` the same in simulated seconds. Added
for context: pedestrian / other collision and timeout rates, path length, minimum clearance
to pedestrians, intrusion ratio (share of steps with a pedestrian inside the personal-space
clearance) and jerk. Clearance between the agent and a pedestrian is the centre distance
minus both half widths (b_y / 2): a body-size-aware distance that needs no box orientation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydro_msgs_py.data import Outcome

PERSONAL_SPACE_M = 0.45  # clearance below which a step counts as an intrusion (proxemics)


@dataclass(frozen=True)
class EpisodeTrace:
    """What one episode leaves behind, whether from the simulator or from a bag.

    Index 0 is the state after reset; entry t+1 the state after step t (T decisions in all).
    """

    dt: float  # s, one decision (the control period)
    agent_xy: np.ndarray  # (T+1, 2) m
    agent_half_width: float  # m
    rewards: np.ndarray  # (T,)
    outcome: Outcome
    ped_xy: Sequence[np.ndarray]  # T+1 arrays (N_t, 2)
    ped_half_width: Sequence[np.ndarray]  # T+1 arrays (N_t,)
    duration: float | None = None  # s of the episode (the last period may end early); None: T dt

    def __post_init__(self) -> None:
        steps = len(self.rewards)
        if self.dt <= 0 or not math.isfinite(self.dt):
            raise ValueError(f'dt: must be a finite value > 0, got {self.dt}')
        if self.duration is not None and not (0 <= self.duration <= steps * self.dt + 1e-9):
            raise ValueError(f'duration: must be in [0, {steps} x dt], got {self.duration}')
        if np.shape(self.agent_xy) != (steps + 1, 2):
            raise ValueError(f'agent_xy: expected shape ({steps + 1}, 2) for {steps} rewards, '
                             f'got {np.shape(self.agent_xy)}')
        if len(self.ped_xy) != steps + 1 or len(self.ped_half_width) != steps + 1:
            raise ValueError(f'ped_xy / ped_half_width: expected {steps + 1} entries, got '
                             f'{len(self.ped_xy)} / {len(self.ped_half_width)}')
        if self.outcome == Outcome.RUNNING:
            raise ValueError('outcome: an evaluated episode must have ended (not RUNNING)')


@dataclass(frozen=True)
class EpisodeMetrics:
    """Metrics of one episode."""

    outcome: str
    success: bool
    ret: float
    steps: int
    path_length: float
    min_clearance: float  # m, inf when no pedestrian was ever present
    intrusion_ratio: float
    mean_jerk: float  # m/s^3, nan for episodes shorter than 3 steps
    seconds: float = math.nan  # simulated s of the episode (nan: a row older than this field)


def clearances(trace: EpisodeTrace) -> np.ndarray:
    """(T+1,) smallest agent-pedestrian clearance at each state (inf where no pedestrian)."""
    out = np.full(len(trace.ped_xy), np.inf)
    for t, (xy, half) in enumerate(zip(trace.ped_xy, trace.ped_half_width)):
        if len(xy):
            dist = np.linalg.norm(np.asarray(xy) - trace.agent_xy[t], axis=1)
            out[t] = float(np.min(dist - np.asarray(half) - trace.agent_half_width))
    return out


def episode_metrics(trace: EpisodeTrace, personal_space: float = PERSONAL_SPACE_M
                    ) -> EpisodeMetrics:
    """Metrics of one episode (see the module docstring for definitions)."""
    xy = np.asarray(trace.agent_xy, dtype=np.float64)
    clear = clearances(trace)
    if len(xy) >= 4:
        jerk = np.diff(xy, n=3, axis=0) / trace.dt**3
        mean_jerk = float(np.mean(np.linalg.norm(jerk, axis=1)))
    else:
        mean_jerk = math.nan
    return EpisodeMetrics(
        outcome=trace.outcome.name.lower(),
        success=trace.outcome == Outcome.SUCCESS,
        ret=float(np.sum(trace.rewards)),
        steps=len(trace.rewards),
        path_length=float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))),
        min_clearance=float(np.min(clear)),
        intrusion_ratio=float(np.mean(clear[1:] < personal_space)) if len(clear) > 1 else 0.0,
        mean_jerk=mean_jerk,
        seconds=float(len(trace.rewards) * trace.dt if trace.duration is None
                      else trace.duration),
    )


def finite_mean(values: Sequence[float]) -> float:
    """Mean over the finite values (nan if there is none)."""
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    return float(arr.mean()) if arr.size else math.nan


def aggregate(episodes: Sequence[EpisodeMetrics]) -> dict[str, float]:
    """SR, AR, TS and the added metrics over a set of episodes."""
    if not episodes:
        raise ValueError('aggregate: no episodes')
    outcomes = [e.outcome for e in episodes]
    n = len(episodes)
    successes = [e for e in episodes if e.success]
    return {
        'episodes': n,
        'SR': sum(e.success for e in episodes) / n,
        'AR': finite_mean([e.ret for e in episodes]),
        'TS': finite_mean([e.steps for e in episodes]),
        'TS_success': finite_mean([e.steps for e in successes]),
        'TS_s': finite_mean([e.seconds for e in episodes]),
        'TS_success_s': finite_mean([e.seconds for e in successes]),
        'collision_pedestrian_rate': outcomes.count('collision_pedestrian') / n,
        'collision_other_rate': outcomes.count('collision_other') / n,
        'timeout_rate': outcomes.count('timeout') / n,
        'path_length_success': finite_mean([e.path_length for e in successes]),
        'min_clearance': finite_mean([e.min_clearance for e in episodes]),
        'intrusion_ratio': finite_mean([e.intrusion_ratio for e in episodes]),
        'mean_jerk': finite_mean([e.mean_jerk for e in episodes]),
    }

