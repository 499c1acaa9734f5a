"""Transitions from the topics, aligned by ``/sim/step`` (no ROS import).

A simulator + policy pair publishes, for every step k of an episode, an observation stamped
S_k, the ``/sim/step`` signal of step k (stamp S_k; reward, terminated and truncated of the
step that led to it) and the policy's command stamped S_k. The transition of step k -> k+1
is (o(S_k), a(S_k), r_{k+1}, o(S_{k+1}), terminated_{k+1}, truncated_{k+1}): ``StepAligner``
collects the three streams of one pair in any arrival order and emits each transition once,
when its five parts are there. Parts more than ``horizon`` stamps old are forgotten; a step
whose transition had not completed by then is counted in ``dropped``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hydro_msgs_py.data import StepSignal


@dataclass(frozen=True)
class Transition:
    """One step of experience."""

    obs: dict[str, np.ndarray]
    command: np.ndarray  # (3,) the body-frame velocity commanded
    reward: float
    next_obs: dict[str, np.ndarray]
    terminated: bool
    truncated: bool


@dataclass
class StepAligner:
    """Aligns observations, commands and step signals of one simulator by stamp."""

    horizon: int = 64  # stamps kept waiting for their other parts
    observations: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    commands: dict[int, np.ndarray] = field(default_factory=dict)
    signals: dict[int, StepSignal] = field(default_factory=dict)  # by stamp
    emitted: set[tuple[int, int]] = field(default_factory=set)  # (episode, step) sent
    dropped: int = 0

    def add_observation(self, stamp: int, obs: dict[str, np.ndarray]) -> list[Transition]:
        self.observations[stamp] = obs
        return self._ready()

    def add_command(self, stamp: int, command: np.ndarray) -> list[Transition]:
        """The first command stamped ``stamp`` is the one the simulator applied."""
        self.commands.setdefault(stamp, np.asarray(command, dtype=np.float64))
        while len(self.commands) > 3 * self.horizon:  # e.g. wall-stamped watchdog stops
            del self.commands[next(iter(self.commands))]
        return self._ready()

    def add_signal(self, signal: StepSignal) -> list[Transition]:
        self.signals[signal.stamp_ns] = signal
        return self._ready()

    def _ready(self) -> list[Transition]:
        out = []
        by_key = {(s.episode, s.step): s for s in self.signals.values()}
        for s0 in sorted(self.signals.values(), key=lambda s: s.stamp_ns):
            key = (s0.episode, s0.step)
            s1 = by_key.get((s0.episode, s0.step + 1))
            if key in self.emitted or s1 is None or s0.stamp_ns not in self.commands:
                continue
            if s0.stamp_ns not in self.observations or s1.stamp_ns not in self.observations:
                continue
            out.append(Transition(self.observations[s0.stamp_ns], self.commands[s0.stamp_ns],
                                  s1.reward, self.observations[s1.stamp_ns], s1.terminated,
                                  s1.truncated))
            self.emitted.add(key)
        self._trim()
        return out

    def _trim(self) -> None:
        """Forget what is more than ``horizon`` stamps behind the newest (a step's parts serve
        the transitions into and out of it, so they are kept until then); count the steps
        whose transition never completed."""
        stamps = sorted(set(self.signals) | set(self.observations))
        for stamp in stamps[:-self.horizon]:
            signal = self.signals.pop(stamp, None)
            if signal is not None:
                key = (signal.episode, signal.step)
                ended = signal.terminated or signal.truncated
                self.dropped += key not in self.emitted and not ended
                self.emitted.discard(key)
            self.observations.pop(stamp, None)
            self.commands.pop(stamp, None)


def action_of(command: np.ndarray, action_space: str, action_map: Any) -> np.ndarray:
    """The SB3 action that commands ``command`` (inverse of the env's ``command_of``)."""
    if action_space == 'discrete':
        return np.asarray(action_map.velocity_to_discrete(command))
    return action_map.velocity_to_box(command).astype(np.float32)
