"""Deterministic evaluation of a trained model or a baseline on a named scenario set.

Every method meets the same crowds: each ``ScenarioSpec`` fixes the scenario and its seed,
the env records the episode (``record_trace``) and ``metrics`` turns it into numbers, the
same code that evaluates a recorded bag. A model acts by its distribution's mode, or, with a
``sample_seed``, by draws from its distribution that the seed and the scenario's seed fix
(``action_draws``).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch as th
from tqdm import tqdm

from hydro_nav_policy.action_draws import draw_categorical, draw_gaussian, episode_generator
from hydro_nav_policy.baselines import BASELINES
from hydro_nav_policy.env import FRAME_BASELINES, EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.metrics import EpisodeMetrics, aggregate, episode_metrics
from hydro_nav_policy.model_io import load_model, read_meta
from hydro_nav_policy.model_trust import sha256_of
from hydro_nav_policy.splits import ScenarioSpec
from hydro_nav_policy.training import action_spaces_of, resolve_encoders


class Agent(Protocol):
    """Something that acts in ``HydroCrowdNavEnv``."""

    name: str

    def reset(self, spec: ScenarioSpec) -> None: ...

    def act(self, obs: dict[str, np.ndarray], env: HydroCrowdNavEnv) -> Any: ...


class PolicyAgent:
    """A trained SB3 model: the mode of its action distribution, or with ``sample_seed`` a
    draw from it (a categorical's masked probabilities, a Gaussian's mean and std clipped to
    the action space) by a generator seeded with (``sample_seed``, the scenario's seed), so
    that each episode is reproducible on its own; action masks and recurrent state handled
    (a recurrent policy only by its mode)."""

    def __init__(self, model: Any, name: str, sample_seed: int | None = None) -> None:
        self.model, self.name = model, name
        self.recurrent = hasattr(model.policy, 'lstm_actor')
        self.masked = type(model).__name__.endswith('MaskablePPO')
        self.sample_seed = sample_seed
        if sample_seed is not None and (self.recurrent
                                        or not hasattr(model.policy, 'get_distribution')):
            raise ValueError(f'{name}: sampled evaluation needs a non-recurrent actor-critic '
                             f'policy (PPO, A2C, TRPO, MaskablePPO)')
        if sample_seed is not None:
            model.policy.set_training_mode(False)  # once, not on every draw

    def reset(self, spec: ScenarioSpec) -> None:
        self.state = None
        self.episode_start = np.ones((1,), dtype=bool)
        self.rng = (None if self.sample_seed is None
                    else episode_generator(self.sample_seed, spec.seed))

    def act(self, obs: dict[str, np.ndarray], env: HydroCrowdNavEnv) -> Any:
        mask = env.action_masks() if self.masked else None
        if self.rng is not None:
            return self.sample(obs, mask)
        kwargs: dict[str, Any] = {'deterministic': True}
        if self.masked:
            kwargs['action_masks'] = mask
        if self.recurrent:
            kwargs.update(state=self.state, episode_start=self.episode_start)
        action, self.state = self.model.predict(obs, **kwargs)
        self.episode_start = np.zeros((1,), dtype=bool)
        return action

    @th.inference_mode()
    def sample(self, obs: dict[str, np.ndarray], mask: np.ndarray | None) -> np.ndarray:
        """A draw from the policy's (masked) action distribution on ``obs`` by ``self.rng``."""
        policy = self.model.policy
        tensor, _ = policy.obs_to_tensor(obs)
        dist = (policy.get_distribution(tensor, action_masks=mask) if self.masked
                else policy.get_distribution(tensor)).distribution
        if isinstance(dist, th.distributions.Categorical):
            return draw_categorical(dist.probs, self.rng)
        if isinstance(dist, th.distributions.Normal):
            return draw_gaussian(dist.mean, dist.stddev, policy.action_space, self.rng)
        raise ValueError(f'{self.name}: sampled evaluation supports categorical and '
                         f'diagonal Gaussian policies, not {type(dist).__name__}')


#: every baseline name: the simulator-reading ones and those acting on contract frames
BASELINE_NAMES = (*BASELINES, *FRAME_BASELINES)


class BaselineAgent:
    """A baseline controller acting through the continuous action space
    (``HydroCrowdNavEnv.baseline_command``: a frame controller is renewed each episode)."""

    def __init__(self, name: str) -> None:
        if name not in BASELINE_NAMES:
            raise ValueError(f'unknown baseline {name!r}; known: {sorted(BASELINE_NAMES)}')
        self.name = name

    def reset(self, spec: ScenarioSpec) -> None:
        """Stateless (the env renews frame controllers at its reset)."""

    def act(self, obs: dict[str, np.ndarray], env: HydroCrowdNavEnv) -> Any:
        return env.config.actions.velocity_to_box(env.baseline_command(self.name))


def model_agent(path: str, env_overrides: dict[str, Any] | None = None,
                sample_seed: int | None = None) -> tuple[PolicyAgent, EnvConfig]:
    """A saved model and the env config it was trained with (observation/action layout);
    ``sample_seed``: act by seeded draws from its distribution (``PolicyAgent``)."""
    model, meta = load_model(path)
    env_cfg = resolve_encoders(EnvConfig.from_dict({**meta['env'], **(env_overrides or {})}),
                               Path(path).parent)
    return PolicyAgent(model, meta['algorithm'], sample_seed), env_cfg


def model_method(path: str | Path, agent: PolicyAgent, env_config: EnvConfig) -> dict[str, Any]:
    """The ``method`` section of a model's results file: its path and the sha256 of its bytes
    (a path such as ``models/default_policy/model.zip`` has held other models over time), the
    algorithm, HR and its terms (Eq. 9-12), the seed, warm start and RL steps of its sidecar,
    how it acts (``sample_seed``; None: its mode), and for an algorithm that acts in either
    action space (``training.action_spaces_of``: PPO, ...) the one it was trained in."""
    reg, meta = env_config.regularization, read_meta(path)
    digest = sha256_of(Path(path).with_suffix('.zip').read_bytes())
    either = len(action_spaces_of(agent.name)) > 1
    return {'model': str(path), 'model_sha256': digest,
            **({'action_space': env_config.action_space} if either else {}),
            'algorithm': agent.name, 'hydro_regularization': reg.enabled, 'seed': meta.get('seed'),
            'warm_start': (meta.get('warm_start') or {}).get('expert'),
            'rl_timesteps': meta['num_timesteps'], 'sample_seed': agent.sample_seed,
            'terms': {'trans': reg.use_trans, 'deform': reg.use_deform,
                      'rotate': reg.use_rotate, 'posture': reg.use_posture}}


def evaluate(agent: Agent, env_config: EnvConfig, specs: Sequence[ScenarioSpec],
             progress: bool = True, env: HydroCrowdNavEnv | None = None) -> list[dict]:
    """One episode per spec (the agent reset with it); a row of metrics per episode."""
    env = env or HydroCrowdNavEnv(replace(env_config, scenario_set=None, record_trace=True))
    if hasattr(agent, 'model'):
        for name in ('observation_space', 'action_space'):
            if getattr(agent.model, name) != getattr(env, name):
                raise ValueError(f'the model\'s {name} {getattr(agent.model, name)} does not '
                                 f'match the environment\'s {getattr(env, name)}')
    rows = []
    for spec in tqdm(specs, desc=f'evaluate {agent.name}', disable=not progress, unit='ep'):
        obs, _ = env.reset(options={'spec': spec})
        agent.reset(spec)
        while True:
            obs, _, terminated, truncated, info = env.step(agent.act(obs, env))
            if terminated or truncated:
                break
        m = episode_metrics(info['trace'])
        rows.append({'cell': spec.cell, 'env': str(spec.env), 'path_type': spec.path_type,
                     'density': spec.density, 'seed': spec.seed, **dataclasses.asdict(m),
                     'hit': info.get('hit')})
    return rows


def summarize(rows: Iterable[dict], by: tuple[str, ...] = ()) -> dict[str, dict[str, float]]:
    """Aggregates over all rows ('all') and per value of the ``by`` fields."""
    fields = [f.name for f in dataclasses.fields(EpisodeMetrics)]
    rows = list(rows)
    groups: dict[str, list] = defaultdict(list)
    for row in rows:
        metrics = EpisodeMetrics(**{f: row[f] for f in fields if f in row})  # old rows too
        groups['all'].append(metrics)
        for key in by:
            groups[f'{key}={row[key]}'].append(metrics)
    return {name: aggregate(ms) for name, ms in groups.items()}


def hit_counts(rows: Iterable[dict]) -> dict[str, int]:
    """How many episodes ended hitting each class (``hit`` of the rows), most first."""
    return dict(Counter(r['hit'] for r in rows if r.get('hit')).most_common())


def pool_validation(results: Iterable[tuple[str, str, dict[str, float]]]
                    ) -> dict[str, dict[str, Any]]:
    """Per model, its validation aggregates over several sets pooled into one: ``results``
    holds (model, set name, that set's aggregate ``{'SR', 'AR', 'episodes'}``); SR and AR
    become episode-weighted means over the model's sets (each set's own figures kept under
    ``sets``). Every model must have been evaluated on the same sets, once each: candidates
    are compared on the same episodes or not at all."""
    pooled: dict[str, dict[str, dict[str, float]]] = defaultdict(dict)
    for model, set_name, agg in results:
        if set_name in pooled[model]:
            raise ValueError(f'validation: {model} has two results on set {set_name!r}')
        pooled[model][set_name] = {k: float(agg[k]) for k in ('SR', 'AR', 'episodes')}
    if not pooled:
        raise ValueError('validation: no results')
    first = sorted(next(iter(pooled.values())))
    for name, by_set in pooled.items():
        if (names := sorted(by_set)) != first:
            raise ValueError(f'validation: {name} was evaluated on sets {names}, another '
                             f'candidate on {first}: compare candidates on the same sets')
    out = {}
    for name, by_set in pooled.items():
        n = sum(a['episodes'] for a in by_set.values())
        out[name] = {'SR': sum(a['SR'] * a['episodes'] for a in by_set.values()) / n,
                     'AR': sum(a['AR'] * a['episodes'] for a in by_set.values()) / n,
                     'episodes': int(n), 'sets': by_set}
    return out


def choose_checkpoint(candidates: dict[str, dict[str, float]]) -> str:
    """The candidate (name -> its validation-set aggregate ``{'SR', 'AR', ...}``) with the
    highest success rate, ties broken by the highest average return: how a model is chosen
    from a run's checkpoint series on the validation set, never on the test set."""
    if not candidates:
        raise ValueError('choose_checkpoint: no candidates')
    for name, agg in candidates.items():
        if not all(math.isfinite(agg.get(k, math.nan)) for k in ('SR', 'AR')):
            raise ValueError(f'choose_checkpoint: {name} has no finite SR and AR')
    return max(candidates, key=lambda n: (candidates[n]['SR'], candidates[n]['AR']))
