"""Training any of the eleven algorithms, with or without Hydrodynamics Regularization.

``TrainConfig`` is ``config/train.yaml`` (RL-Zoo-style hyperparameters per algorithm),
validated at load; ``train()`` builds the vectorized ``HydroCrowdNav-v0``, the (regularized)
model, trains with a progress bar, TensorBoard logs and atomic periodic checkpoints, resumes
from the last checkpoint after an interruption, and saves the final model with its full
config (``model_io``).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
import os
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import torch
import yaml
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from hydro_msgs_py.params import project_path
from hydro_msgs_py.provenance import provenance, repo_relative
from hydro_nav_policy.algorithms import ALGORITHMS
from hydro_nav_policy.env import ACTION_SPACES, SET_KEYS, EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.feature_extractor import default_encoder_path
from hydro_nav_policy.hydro_obs import HydroCombinedExtractor
from hydro_nav_policy.imitation import WarmStart, dagger
from hydro_nav_policy.model_io import (
    beside_model,
    load_model,
    read_meta,
    save_model,
    sidecar_path,
)
from hydro_nav_policy.model_trust import sha256_of
from hydro_nav_policy.regularization import HydroRegConfig, load_regularization_yaml

#: ablation name -> the HydroRegConfig switch it turns off (Table II)
ABLATIONS = {'trans': 'use_trans', 'deform': 'use_deform', 'rotate': 'use_rotate',
             'posture': 'use_posture'}
VEC_ENVS = {'subproc': SubprocVecEnv, 'dummy': DummyVecEnv}
#: algorithms a behaviour-cloning warm start applies to (a feed-forward actor-critic policy)
WARM_STARTABLE = tuple(name for name, cls in sorted(ALGORITHMS.items())
                       if issubclass(cls, OnPolicyAlgorithm) and name != 'recurrent_ppo')
#: the env's action space name of each gymnasium space class an algorithm can act in
SPACE_NAMES = {spaces.Discrete: 'discrete', spaces.Box: 'continuous'}
CHECKPOINT = 'checkpoint'
SERIES = 'checkpoints'  # the kept series: SERIES/step_<env steps>.zip (+ .json)
FINAL = 'model'
IMITATION = 'imitation'  # the warm-started policy before reinforcement learning


KEEP_RANGE = (0, 10000)  # keep_checkpoints


def int_setting(name: str, value: Any, lo: int, hi: int) -> int:
    """``value`` if it is an integer in [lo, hi]; else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f'{name}: {value!r} is outside the allowed range [{lo}, {hi:g}]')
    return value


@dataclass(frozen=True)
class AlgoSpec:
    """One algorithm's entry of train.yaml."""

    action_space: str
    policy: str
    hyperparams: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TrainConfig:
    """``config/train.yaml``."""

    env: Path
    regularization: Path
    n_envs: int = 2
    vec_env: str = 'subproc'
    checkpoint_every: int = 20000
    keep_checkpoints: int = 0  # of the series (0: only the latest, overwritten)
    algorithms: dict[str, AlgoSpec] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path | str) -> TrainConfig:
        """Read and validate; every error names the file and the key."""
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except OSError as err:
            raise ValueError(f'{path}: {err}') from None
        except yaml.YAMLError as err:
            raise ValueError(f'{path}: not valid YAML: {" ".join(str(err).split())}') from None
        if not isinstance(data, dict):
            raise ValueError(f'{path}: expected a map of settings, got {data!r}')

        def bad(msg: str) -> ValueError:
            return ValueError(f'{path}: {msg}')

        known = {f.name for f in dataclasses.fields(cls)}
        if set(data) - known:
            raise bad(f'unknown key(s) {sorted(set(data) - known)}; allowed: {sorted(known)}')
        algos = {}
        for name, entry in (data.get('algorithms') or {}).items():
            if name not in ALGORITHMS:
                raise bad(f'algorithms.{name}: unknown algorithm; known: {sorted(ALGORITHMS)}')
            unknown = set(entry) - {'action_space', 'policy', 'hyperparams'}
            if unknown or 'action_space' not in entry or 'policy' not in entry:
                raise bad(f'algorithms.{name}: needs action_space and policy (and optional '
                          f'hyperparams); unknown: {sorted(unknown)}')
            if entry['action_space'] not in ACTION_SPACES:
                raise bad(f'algorithms.{name}.action_space: {entry["action_space"]!r} is not '
                          f'one of {list(ACTION_SPACES)}')
            algos[name] = AlgoSpec(entry['action_space'], entry['policy'],
                                   dict(entry.get('hyperparams') or {}))
        try:
            n_envs = int_setting('n_envs', data.get('n_envs', 2), 1, 64)
            every = int_setting('checkpoint_every', data.get('checkpoint_every', 20000), 100,
                                10**9)
            keep = int_setting('keep_checkpoints', data.get('keep_checkpoints', 0),
                               *KEEP_RANGE)
        except ValueError as err:
            raise bad(str(err)) from None
        vec = data.get('vec_env', 'subproc')
        if vec not in VEC_ENVS:
            raise bad(f'vec_env: {vec!r} is not one of {sorted(VEC_ENVS)}')
        return cls(env=project_path(data.get('env', 'config/env.yaml')),
                   regularization=project_path(data.get('regularization',
                                                        'config/regularization.yaml')),
                   n_envs=n_envs, vec_env=vec, checkpoint_every=every,
                   keep_checkpoints=keep, algorithms=algos)


@dataclass(frozen=True)
class RunSpec:
    """Everything one training run is made of (saved with the model)."""

    algorithm: str
    seed: int
    timesteps: int
    env: EnvConfig
    regularization: HydroRegConfig
    algo: AlgoSpec
    n_envs: int
    vec_env: str
    checkpoint_every: int
    warm_start: WarmStart | None = None
    keep_checkpoints: int = 0
    warm_from: str | None = None  # a run folder whose policy before RL this run adopts
    continue_from: str | None = None  # a trained model whose RL this run continues

    def meta(self) -> dict[str, Any]:
        return {
            'seed': self.seed, 'timesteps': self.timesteps,
            'env': self.env.to_dict(), 'regularization': self.regularization.to_dict(),
            'warm_start': None if self.warm_start is None else self.warm_start.to_dict(),
            'warm_from': self.warm_from, 'continue_from': self.continue_from,
            'policy': self.algo.policy, 'hyperparams': self.algo.hyperparams,
            'n_envs': self.n_envs, 'vec_env': self.vec_env,
            **provenance(),
        }


def hyperparam_defaults(algorithm: str) -> dict[str, Any]:
    """The keyword arguments the algorithm's class takes, with their defaults (its own and
    every base class's ``__init__``; ``inspect.Parameter.empty`` where there is none)."""
    out: dict[str, Any] = {}
    for cls in ALGORITHMS[algorithm].__mro__:
        if '__init__' in vars(cls):
            for name, param in inspect.signature(cls.__init__).parameters.items():
                if param.kind in (param.POSITIONAL_OR_KEYWORD, param.KEYWORD_ONLY):
                    out.setdefault(name, param.default)
    for name in ('self', 'policy', 'env', 'hydro_reg', 'action_map'):
        out.pop(name, None)
    return out


def check_hyperparams(algorithm: str, hyperparams: dict[str, Any]) -> None:
    """ValueError naming a hyperparameter the algorithm does not take, or one whose value is
    not of its default's type (an int, a number, a bool) or is negative where the default is
    not (``gradient_steps: -1`` allowed, SB3's "as many as steps")."""
    defaults = hyperparam_defaults(algorithm)
    for name, value in hyperparams.items():
        if name not in defaults:
            raise ValueError(f'hyperparameter {name!r}: {algorithm} takes none such; known: '
                             f'{sorted(defaults)}')
        default = defaults[name]
        if isinstance(default, bool):
            ok, kind = isinstance(value, bool), 'true or false'
        elif isinstance(default, int):
            ok, kind = isinstance(value, int) and not isinstance(value, bool), 'an integer'
        elif isinstance(default, float):
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            kind = 'a number'
        else:
            continue
        if not ok:
            raise ValueError(f'hyperparameter {name}: expected {kind}, got {value!r}')
        if default >= 0 > value and not (name == 'gradient_steps' and value == -1):
            raise ValueError(f'hyperparameter {name}: must be >= 0, got {value!r}')


def action_spaces_of(algorithm: str) -> tuple[str, ...]:
    """The env action spaces (``ACTION_SPACES`` names) ``algorithm`` trains in, with or
    without HR: PPO, A2C, TRPO and RecurrentPPO either, DQN and QR-DQN discrete, ...."""
    return tuple(SPACE_NAMES[s] for s in ALGORITHMS[algorithm].hydro_action_spaces)


def run_spec(config: TrainConfig, algorithm: str, seed: int, timesteps: int, hr: bool = True,
             ablate: tuple[str, ...] = (), env_overrides: dict[str, Any] | None = None,
             hyper_overrides: dict[str, Any] | None = None,
             n_envs: int | None = None, vec_env: str | None = None,
             warm_start: WarmStart | None = None,
             keep_checkpoints: int | None = None, warm_from: Path | str | None = None,
             action_space: str | None = None,
             continue_from: Path | str | None = None) -> RunSpec:
    """Resolve a run: the algorithm's entry, the env and regularization configs, overrides.
    ``warm_from``: a run folder whose policy before RL (``imitation.zip``) this run adopts
    instead of cloning its own (``adopted_warm_start``): its warm-start settings become this
    run's, and every other setting its policy depends on must be the same.
    ``action_space``: instead of the algorithm's entry's (one of ``action_spaces_of``).
    ``continue_from``: a run folder whose final model (``model.zip``) this run trains on
    (``continued_model``): its warm start (cloned or adopted) is this run's history too."""
    if continue_from is not None:
        if warm_start is not None or warm_from is not None:
            raise ValueError('--continue-from: the warm start is that run\'s; drop '
                             '--warm-start and --warm-from')
        source = Path(continue_from) / f'{FINAL}.zip'
        if not source.is_file():
            raise ValueError(f'--continue-from: {source} does not exist (a trained run '
                             'folder holds one)')
        history = read_meta(source)
        warm_start = WarmStart(**history['warm_start']) if history.get('warm_start') else None
        warm_from = history.get('warm_from')
        continue_from = repo_relative(str(source.resolve()), project_path('.').resolve())
    elif warm_from is not None:
        if warm_start is not None:
            raise ValueError('--warm-from: the warm start is that run\'s; drop --warm-start')
        warm_start = WarmStart(**source_warm_start(Path(warm_from)))
        # repo-relative when inside the repository, as results files name paths
        warm_from = repo_relative(str(Path(warm_from).resolve()), project_path('.').resolve())
    if algorithm not in config.algorithms:
        raise ValueError(f'unknown algorithm {algorithm!r}; configured: '
                         f'{sorted(config.algorithms)}')
    if warm_start is not None and algorithm not in WARM_STARTABLE:
        raise ValueError(f'a warm start needs an on-policy actor-critic algorithm '
                         f'({", ".join(WARM_STARTABLE)}), not {algorithm!r}')
    if timesteps < 1:
        raise ValueError(f'timesteps: must be >= 1, got {timesteps}')
    unknown = set(ablate) - set(ABLATIONS)
    if unknown:
        raise ValueError(f'unknown ablation(s) {sorted(unknown)}; known: {sorted(ABLATIONS)}')
    algo = config.algorithms[algorithm]
    if action_space is not None:
        if action_space not in action_spaces_of(algorithm):
            raise ValueError(f'action_space: {algorithm} acts in '
                             f'{" or ".join(action_spaces_of(algorithm))} action spaces, not '
                             f'{action_space!r}')
        algo = replace(algo, action_space=action_space)
    algo = replace(algo, hyperparams={**algo.hyperparams, **(hyper_overrides or {})})
    check_hyperparams(algorithm, algo.hyperparams)
    reg, amap = load_regularization_yaml(config.regularization)
    reg = replace(reg, enabled=hr, **{ABLATIONS[a]: False for a in ablate})
    env = EnvConfig.from_dict({**EnvConfig.load(config.env).to_dict(), **(env_overrides or {})})
    decided = sorted(set(env_overrides or {}) & set(SET_KEYS))
    if decided and env.scenario_set is not None:
        raise ValueError(f'env {", ".join(decided)}: the scenario set {env.scenario_set!r} '
                         f'decides {", ".join(SET_KEYS)}; add scenario_set=null to use '
                         f'{", ".join(f"{k}={env_overrides[k]!r}" for k in decided)}')
    env = replace(env, action_space=algo.action_space, regularization=reg, actions=amap)
    if vec_env is not None and vec_env not in VEC_ENVS:
        raise ValueError(f'vec_env: {vec_env!r} is not one of {sorted(VEC_ENVS)}')
    keep = (config.keep_checkpoints if keep_checkpoints is None else
            int_setting('keep_checkpoints', keep_checkpoints, *KEEP_RANGE))
    return RunSpec(algorithm, seed, timesteps, env, reg, algo, n_envs or config.n_envs,
                   vec_env or config.vec_env, config.checkpoint_every, warm_start, keep,
                   warm_from, continue_from)


def source_warm_start(run: Path) -> dict[str, Any]:
    """The warm-start settings of the run folder ``run``'s policy before RL
    (``imitation.zip``'s sidecar); ValueError when it has none."""
    path = run / f'{IMITATION}.zip'
    if not path.is_file():
        raise ValueError(f'--warm-from: {path} does not exist (a run folder trained with '
                         '--warm-start holds one)')
    warm = read_meta(path).get('warm_start')
    if not warm:
        raise ValueError(f'--warm-from: {path} names no warm start in its sidecar')
    return warm


def worker_env(config: EnvConfig) -> HydroCrowdNavEnv:
    """An env for a SubprocVecEnv worker, with one torch thread: a forkserver worker starts
    with torch's default of a thread per core, and workers that each spin that many threads
    through the env's image encoders oversubscribe the cores (with two runs of two workers
    on 2 cores, demonstration collection slowed down many times over)."""
    torch.set_num_threads(1)
    return HydroCrowdNavEnv(config)


def make_env(spec: RunSpec, seed: int, out: Path) -> VecEnv:
    """The vectorized training env of a run stored in ``out``."""
    env = resolve_encoders(spec.env, out)
    factory = HydroCrowdNavEnv if spec.vec_env == 'dummy' else worker_env
    return make_vec_env(functools.partial(factory, env), n_envs=spec.n_envs,
                        seed=seed, vec_env_cls=VEC_ENVS[spec.vec_env])


def bundle_encoders(env: EnvConfig, out: Path) -> EnvConfig:
    """Copy the run's frozen encoders into ``out/encoders`` and point the env config at them
    (paths relative to ``out``), so a model folder is complete and later encoder files
    elsewhere cannot change what it sees."""
    folder = out / 'encoders'
    folder.mkdir(exist_ok=True)
    paths = {}
    for sensor in ('fpv', 'bev'):
        given = getattr(env, f'{sensor}_encoder')
        source = Path(given) if given else default_encoder_path(sensor)
        if not source.is_absolute():
            source = out / source
        target = folder / f'{sensor}.pt'
        if source.resolve() != target.resolve():
            shutil.copyfile(source, target)
        paths[f'{sensor}_encoder'] = str(target.relative_to(out))
    return replace(env, **paths)


def resolve_encoders(env: EnvConfig, model_dir: Path) -> EnvConfig:
    """Encoder paths of a saved run's env config, made absolute against its folder."""
    return replace(env, **{key: beside_model(getattr(env, key), model_dir)
                           for key in ('fpv_encoder', 'bev_encoder')})


class AtomicCheckpoint(BaseCallback):
    """Every ``every`` env steps: model (+ replay buffer) to ``out/checkpoint.*``, atomically,
    and, with ``keep`` > 0, a copy into the series ``out/checkpoints/`` (the newest ``keep``
    stay: for choosing a model after the run); ends training once the wall-clock
    ``deadline`` (time.monotonic()) has passed."""

    def __init__(self, out: Path, every: int, meta: dict[str, Any], algorithm: str,
                 deadline: float | None = None, keep: int = 0) -> None:
        super().__init__()
        self.out, self.every, self.meta, self.algorithm = out, every, meta, algorithm
        self.deadline, self.keep = deadline, keep
        self._last = 0

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.every:
            self._last = self.num_timesteps
            save_checkpoint(self.model, self.out, self.algorithm, self.meta)
            if self.keep:
                keep_in_series(self.out, self.num_timesteps, self.keep)
        return self.deadline is None or time.monotonic() < self.deadline


def keep_in_series(out: Path, steps: int, keep: int) -> Path:
    """Copy the latest checkpoint into ``out/checkpoints/step_<steps>.zip`` (sidecar first,
    each atomically: an entry's model always has its sidecar); remove all but the newest
    ``keep`` entries. Returns the entry's path."""
    folder = out / SERIES
    folder.mkdir(exist_ok=True)
    entry = folder / f'step_{steps:010d}.zip'
    # the sidecar's bundled encoders are relative to ``out``: the entry's folder is one deeper
    meta = json.loads(sidecar_path(out / f'{CHECKPOINT}.zip').read_text())
    for key in ('fpv_encoder', 'bev_encoder'):
        value = meta.get('env', {}).get(key)
        if value and not Path(value).is_absolute():
            meta['env'][key] = str(Path('..') / value)
    tmp = sidecar_path(entry).with_name(f'.{sidecar_path(entry).name}.tmp')
    tmp.write_text(json.dumps(meta, indent=2) + '\n')
    os.replace(tmp, sidecar_path(entry))
    tmp = entry.with_name(f'.{entry.name}.tmp')
    shutil.copyfile(out / f'{CHECKPOINT}.zip', tmp)
    os.replace(tmp, entry)
    for old in sorted(folder.glob('step_*.zip'))[:-keep]:
        old.unlink()
        sidecar_path(old).unlink(missing_ok=True)
    return entry


def save_checkpoint(model: Any, out: Path, algorithm: str, meta: dict[str, Any]) -> None:
    """Replay buffer first, then the model: a checkpoint's model never outruns its buffer."""
    if isinstance(model, OffPolicyAlgorithm):
        tmp = out / 'replay_buffer.tmp.pkl'
        model.save_replay_buffer(tmp)
        os.replace(tmp, out / 'replay_buffer.pkl')
    save_model(model, out / CHECKPOINT, algorithm, meta)


def train(spec: RunSpec, out: Path, resume: bool = False, progress_bar: bool = True,
          max_minutes: float | None = None) -> Path:
    """Train (or resume) the run into ``out``; returns the final model's path. With
    ``max_minutes``, training stops at that wall-clock budget, counted from this call (a warm
    start's demonstrations and cloning included; the sidecar's num_timesteps says how far it
    got)."""
    deadline = None if max_minutes is None else time.monotonic() + 60.0 * max_minutes
    out = Path(out)
    ckpt = out / f'{CHECKPOINT}.zip'
    if (out / f'{FINAL}.zip').exists() and not resume:
        raise ValueError(f'{out} already holds a trained model; use another --out or --resume')
    if ckpt.exists() and not resume:
        raise ValueError(f'{out} holds a checkpoint of an interrupted run: pass --resume')
    out.mkdir(parents=True, exist_ok=True)
    spec = replace(spec, env=bundle_encoders(spec.env, out))
    venv = make_env(spec, spec.seed, out)
    meta = spec.meta()
    try:
        if resume and ckpt.exists():
            model = resume_model(out, venv, spec, meta)
            if isinstance(model, OffPolicyAlgorithm) and (out / 'replay_buffer.pkl').exists():
                model.load_replay_buffer(out / 'replay_buffer.pkl')
        elif resume and (out / f'{FINAL}.zip').exists():
            read_meta(out / f'{FINAL}.zip')
            return out / f'{FINAL}.zip'
        elif spec.continue_from is not None:
            model = continued_model(venv, spec, out, meta)
        else:
            cls = ALGORITHMS[spec.algorithm]
            model = cls(spec.algo.policy, venv, seed=spec.seed, verbose=0,
                        tensorboard_log=str(out / 'tensorboard'),
                        hydro_reg=spec.regularization, action_map=spec.env.actions,
                        **spec.algo.hyperparams)
            if spec.warm_from is not None:
                adopted_warm_start(model, spec, out, meta)
            elif spec.warm_start is not None:
                warm_start(model, venv, spec, out, meta, progress_bar)
        remaining = spec.timesteps - model.num_timesteps
        if remaining > 0:
            model.learn(total_timesteps=remaining, reset_num_timesteps=False,
                        tb_log_name=spec.algorithm, progress_bar=progress_bar,
                        callback=AtomicCheckpoint(out, spec.checkpoint_every, meta,
                                                  spec.algorithm, deadline,
                                                  spec.keep_checkpoints))
        return save_model(model, out / FINAL, spec.algorithm, meta)
    finally:
        venv.close()



#: the settings a resumed run must share with its checkpoint (the budget may grow)
RESUME_KEYS = ('seed', 'env', 'regularization', 'warm_start', 'warm_from', 'continue_from',
               'policy', 'hyperparams', 'n_envs', 'vec_env')
#: what a run adopting another's policy before RL (``adopted_warm_start``) may set otherwise
#: (the budget is not compared at all): the regularizer, on or off, its terms (Table II) and
#: weights, none of which the cloning reads
ADOPT_FREE = ('regularization', 'warm_from')


def run_relative_encoders(meta: dict[str, Any], folder: Path, out: Path) -> dict[str, Any]:
    """``meta`` of a model in ``folder`` with its bundled encoder paths relative to the run
    folder ``out`` (how the run's own config names them; a series entry's are ``../``)."""
    env = dict(meta.get('env') or {})
    for key in ('fpv_encoder', 'bev_encoder'):
        value = env.get(key)
        if value and not Path(value).is_absolute():
            env[key] = os.path.relpath(os.path.normpath(folder / value), out)
    return {**meta, 'env': env}


def given_hyperparams(meta: dict[str, Any]) -> dict[str, Any]:
    """``meta`` with its hyperparameters as given: without the feature extractor the
    regularized algorithms add to ``policy_kwargs`` where none is named (``algorithms.mixin``;
    a sidecar saved after the model was built names it, a run about to build one does not)."""
    kwargs = (meta.get('hyperparams') or {}).get('policy_kwargs')
    if not isinstance(kwargs, dict):
        return meta
    kwargs = {k: v for k, v in kwargs.items() if not (
        k == 'features_extractor_class' and str(v) == str(HydroCombinedExtractor))}
    return {**meta, 'hyperparams': {**meta['hyperparams'], 'policy_kwargs': kwargs}}


def differing_settings(saved: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    """The ``RESUME_KEYS`` (``key.subkey`` inside a map) whose values differ, hyperparameters
    as given (``given_hyperparams``)."""
    out = []
    saved, wanted = given_hyperparams(saved), given_hyperparams(wanted)
    for key in RESUME_KEYS:
        a, b = saved.get(key), json.loads(json.dumps(wanted.get(key), default=str))
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f'{key}.{k}' for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        elif a != b:
            out.append(key)
    return out


def resume_model(out: Path, venv: VecEnv, spec: RunSpec, meta: dict[str, Any]) -> Any:
    """The interrupted run's model: OUT/checkpoint, else (truncated, unreadable) the newest
    intact one of the series, saying so. Settings other than the checkpoint's are refused,
    naming them (the sidecar would claim what the model is not)."""
    ckpt = out / f'{CHECKPOINT}.zip'
    candidates = [ckpt, *sorted((out / 'checkpoints').glob('step_*.zip'), reverse=True)]
    for path in candidates:
        try:
            saved = read_meta(path)
        except ValueError as err:
            print(f'[train] {path}: cannot resume from it ({err})')
            continue
        differ = differing_settings(run_relative_encoders(saved, path.parent, out), meta)
        if differ:
            raise ValueError(f'--resume with settings other than {path}\'s: '
                             f'{", ".join(differ)}; resume with the same settings or train '
                             'into another --out')
        try:
            model, _ = load_model(path, env=venv, algorithm=spec.algorithm)
        except (ValueError, RuntimeError, EOFError, OSError) as err:  # truncated, unreadable
            print(f'[train] {path}: cannot resume from it ({err})')
            continue
        if path != ckpt:
            print(f'[train] resuming from {path}, the newest intact checkpoint')
        model._last_obs = None  # saved from envs this process never made: learn() resets
        return model
    raise ValueError(f'{out}: no intact checkpoint to resume from')


def warm_start(model: Any, venv: VecEnv, spec: RunSpec, out: Path, meta: dict[str, Any],
               progress: bool) -> None:
    """Behaviour-clone the run's ``warm_start.expert`` into a new model (``imitation``), then
    its DAgger rounds (``imitation.dagger``), saved as ``out/imitation.zip`` (the policy before
    RL, to evaluate what RL adds) with the run's ``meta`` (its provenance taken when the run
    started, as every checkpoint's: a tree edited while the run clones is not the run's);
    the expert's demonstrations' statistics and the per-epoch
    losses of their cloning go to ``out/warm_start.json`` (``student_*``: the untrained
    policy's score on them), each DAgger round's under ``rounds``."""
    warm, start = spec.warm_start, time.monotonic()
    first, *later = dagger(model.policy, venv, warm, model.gamma, spec.seed, progress=progress)
    save_model(model, out / IMITATION, spec.algorithm, meta)
    record = {'warm_start': warm.to_dict(), 'demonstration_steps': first['steps'],
              'episodes': first['episodes'], 'expert_successes': first['successes'],
              **{key: value for key, value in first.items()
                 if key.startswith(('student_', 'held_out_')) or key == 'chosen_epoch'},
              'seconds': round(time.monotonic() - start, 1), 'epochs': first['epochs'],
              'rounds': later}
    (out / 'warm_start.json').write_text(json.dumps(record, indent=1) + '\n')
    print(f'[train] warm start: {first["steps"]} steps of {warm.expert} ({first["episodes"]} '
          f'episodes, {first["successes"]} successes), {epochs_run(first)}, '
          f'final nll {first["nll"]:.3f}, {scores(first)}', flush=True)
    for r in later:
        print(f'[train] DAgger round {r["round"]}: {r["steps"]} steps (beta {r["beta"]:.3g}, '
              f'{r["episodes"]} episodes, {r["successes"]} successes), student before: '
              f'{scores(r, "student_")}; {r["dataset_steps"]} steps in all, '
              f'{epochs_run(r)}, final nll {r["nll"]:.3f}, {scores(r)}', flush=True)


def adopted_warm_start(model: Any, spec: RunSpec, out: Path, meta: dict[str, Any]) -> None:
    """Start RL from the policy before RL of the run folder ``spec.warm_from`` instead of
    cloning again: the weights of its ``imitation.zip`` (the cloning's own optimizer is not
    the model's, so nothing else carries over), saved as this run's ``out/imitation.zip``,
    and its ``warm_start.json`` with where it came from. The source must have been trained
    with every setting but the regularizer's and the budget the same (``ADOPT_FREE``), and
    on encoders of the same bytes; else ValueError naming what differs. The source may be
    another algorithm's whose policy network is the same (MaskablePPO's for PPO: one network,
    RL with and without action masks). The policy weights
    are then those this run's own warm start would give at its seed; the crowds RL meets
    are not (the cloning's episodes advanced the envs of a run that cloned itself)."""
    source = project_path(spec.warm_from)
    path = source / f'{IMITATION}.zip'
    differ = settings_apart(path, out, meta, free=ADOPT_FREE)
    if differ:
        raise ValueError(f'--warm-from {source}: its policy before RL was trained with other '
                         f'settings: {", ".join(differ)}')
    adopted, source_meta = load_model(path)  # another algorithm's too (PPO from MaskablePPO)
    model.policy.load_state_dict(adopted.policy.state_dict())
    save_model(model, out / IMITATION, spec.algorithm, meta)
    record = json.loads((source / 'warm_start.json').read_text())
    record['adopted_from'] = {'run': spec.warm_from, 'algorithm': source_meta['algorithm'],
                              'imitation_sha256': sha256_of(path.read_bytes()),
                              'source_seconds': record.pop('seconds')}  # its cloning's time
    (out / 'warm_start.json').write_text(json.dumps(record, indent=1) + '\n')
    print(f'[train] warm start adopted from {spec.warm_from}/{IMITATION}.zip (no cloning of its '
          'own)', flush=True)  # repo-relative: the log is committed with the run


def settings_apart(path: Path, out: Path, meta: dict[str, Any],
                   free: tuple[str, ...]) -> list[str]:
    """The ``RESUME_KEYS`` in which the model ``path``'s sidecar differs from a run's
    ``meta`` (``key.subkey``), but for those under ``free``; its encoders are compared by
    their bytes with the run folder ``out``'s (``env.fpv_encoder (its bytes)``)."""
    apart = ('regularization', 'fpv_encoder', 'bev_encoder')

    def compared(m: dict[str, Any]) -> dict[str, Any]:  # an older sidecar: defaults filled
        warm = m.get('warm_start')
        return {**m, 'env': {k: v for k, v in m['env'].items() if k not in apart},
                'warm_start': WarmStart(**warm).to_dict() if warm else None}

    differ = [k for k in differing_settings(compared(read_meta(path)), compared(meta))
              if k.split('.')[0] not in free]
    for sensor in ('fpv', 'bev'):
        if (path.parent / 'encoders' / f'{sensor}.pt').read_bytes() != (
                out / 'encoders' / f'{sensor}.pt').read_bytes():
            differ.append(f'env.{sensor}_encoder (its bytes)')
    return differ


def continued_model(venv: VecEnv, spec: RunSpec, out: Path, meta: dict[str, Any]) -> Any:
    """The model ``spec.continue_from`` to train on: the same recipe given more steps (its
    RL goes on from its ``num_timesteps``, which the budget counts). Every setting must be
    the model's (``RESUME_KEYS``, the regularizer's included: a continuation is one run,
    longer), else ValueError naming what differs. The optimizer's state is the model's
    (empty for a copy ``keep_models.py`` made: Adam starts afresh), the envs and the random
    generators start from the run's seed."""
    path = project_path(spec.continue_from)
    differ = settings_apart(path, out, meta, free=('continue_from',))
    if differ:
        raise ValueError(f'--continue-from {path}: that model was trained with other '
                         f'settings: {", ".join(differ)}')
    model, source_meta = load_model(path, env=venv, algorithm=spec.algorithm)
    model.set_random_seed(spec.seed)  # the envs too: learn() resets them, not the saved
    model._last_obs = None  # observation of an episode these envs never played
    model.tensorboard_log = str(out / 'tensorboard')
    print(f'[train] continuing {spec.continue_from} from its step {model.num_timesteps} '
          f'(trained at {str(source_meta.get("git_revision"))[:12]})', flush=True)
    return model


def epochs_run(stats: dict[str, Any]) -> str:
    """'40 epochs', or '12 epochs, epoch 6 kept (held-out agreement 0.381)' for a cloning
    that chose its epoch on held-out steps (``imitation.behaviour_clone``)."""
    history = stats['epochs']
    if 'chosen_epoch' not in stats:
        return f'{len(history)} epochs'
    chosen = history[stats['chosen_epoch']]
    held = ', '.join(f'held-out {key.removeprefix("held_out_")} {value:.3f}'
                     for key, value in chosen.items() if key.startswith('held_out_'))
    return f'{len(history)} epochs, epoch {stats["chosen_epoch"]} kept ({held})'


def scores(stats: dict[str, Any], prefix: str = '') -> str:
    """'agreement 0.912' (discrete) or 'mean_max_abs_error 0.081' (continuous) of ``stats``."""
    return ', '.join(f'{key} {stats[prefix + key]:.3f}'
                     for key in ('agreement', 'mean_max_abs_error') if prefix + key in stats)
