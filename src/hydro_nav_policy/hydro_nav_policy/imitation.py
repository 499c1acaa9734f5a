"""Warm start by imitation: behaviour cloning of a baseline controller before RL.

The CrowdNav line of work (Chen et al. 2019, SARL) pretrains its value network on
demonstrations of a hand-made controller before reinforcement learning; this module does the
same for SB3's actor-critic policies. ``collect_demonstrations`` runs a baseline of
``EXPERTS`` in the training envs (a baseline of ``baselines.BASELINES`` on privileged
state, or the local planner on the contract frames: the same controller the
evaluation reports), ``behaviour_clone`` fits the policy's action distribution to the
demonstrated actions (negative log-likelihood, action masks applied) and its value head to
the demonstrations' discounted returns. ``dagger`` adds DAgger (Ross et al. 2011) rounds
after that cloning: the cloned policy (the student) drives, the expert labels the states it
visits, and the policy is cloned again on all the data so far. With ``holdout``, each round's
latest steps are held out of the fit and the cloning keeps the epoch whose weights agree best
with the expert there (early stopping, ``patience``): the cloned policy otherwise memorises
its tens of thousands of steps (training agreement 0.92 against 0.26-0.31 on the next
round's states, ``results/train/mppo_dagger4_prog_lp_hr_sfpv_s0/warm_start.json``).
Reinforcement learning (with or without the Hydrodynamics Regularization) then starts from
that policy.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch as th
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnv
from tqdm import tqdm

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.baselines import BASELINES
from hydro_nav_policy.local_planner import LocalPlanner

#: the controllers a warm start can imitate (``HydroCrowdNavEnv.baseline_command`` names)
EXPERTS = (*BASELINES, LocalPlanner.name)


@dataclass(frozen=True)
class WarmStart:
    """What to imitate and for how long (saved with the model)."""

    expert: str = 'straight_to_goal'
    steps: int = 20000       # demonstration env steps (all envs together)   [1, 1e8]
    epochs: int = 10         # passes over the demonstrations                [1, 1000]
    batch_size: int = 256    #                                               [1, 1e6]
    learning_rate: float = 1.0e-3  #                                         (0, 1]
    value_weight: float = 0.5      # weight of the value-regression term     [0, 100]
    dagger_rounds: int = 0   # DAgger rounds after the cloning (0: cloning only) [0, 100]
    dagger_steps: int | None = None  # env steps per DAgger round (None: steps)   [1, 1e8]
    dagger_beta: float = 0.5  # round k executes the expert's action with        [0, 1]
    #                           probability dagger_beta**k, else the student's
    holdout: float = 0.0  # share of each round's steps (its latest) held out of   [0, 0.5]
    #                       the fit; the cloning keeps the epoch best on them (0: the last)
    patience: int = 0  # with holdout: stop once this many epochs in a row do   [0, 1000]
    #                    not beat the best held-out score (0: run every epoch)

    def __post_init__(self) -> None:
        if self.expert not in EXPERTS:
            raise ValueError(f'warm_start.expert: unknown baseline {self.expert!r}; known: '
                             f'{sorted(EXPERTS)}')
        for name, low, high in (('steps', 1, 10**8), ('epochs', 1, 1000),
                                ('batch_size', 1, 10**6), ('dagger_rounds', 0, 100),
                                ('dagger_steps', 1, 10**8), ('patience', 0, 1000)):
            value = getattr(self, name)
            if name == 'dagger_steps' and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ValueError(f'warm_start.{name}: {value!r} is outside the allowed range '
                                 f'[{low}, {high}]')
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f'warm_start.learning_rate: {self.learning_rate!r} is outside '
                             '(0, 1]')
        if not 0.0 <= self.value_weight <= 100.0:
            raise ValueError(f'warm_start.value_weight: {self.value_weight!r} is outside '
                             '[0, 100]')
        holdout = self.holdout
        if isinstance(holdout, bool) or not isinstance(holdout, int | float) or not (
                0 <= holdout <= 0.5):
            raise ValueError(f'warm_start.holdout: {holdout!r} is outside the allowed range '
                             '[0, 0.5]')
        if self.patience and not holdout:
            raise ValueError('warm_start.patience: needs warm_start.holdout > 0 (the held-out '
                             'steps it watches)')
        beta = self.dagger_beta
        if isinstance(beta, bool) or not isinstance(beta, int | float) or not 0 <= beta <= 1:
            raise ValueError(f'warm_start.dagger_beta: {beta!r} is outside the allowed range '
                             '[0, 1]')

    @property
    def round_steps(self) -> int:
        """Env steps of one DAgger round (all envs together)."""
        return self.steps if self.dagger_steps is None else self.dagger_steps

    @classmethod
    def from_settings(cls, expert: str, settings: dict[str, Any]) -> WarmStart:
        """``expert`` with the given settings (every field but ``expert``); unknown keys are
        an error naming them."""
        allowed = set(cls.__dataclass_fields__) - {'expert'}
        if set(settings) - allowed:
            raise ValueError(f'warm_start: unknown key(s) {sorted(set(settings) - allowed)}; '
                             f'allowed: {sorted(allowed)}')
        return cls(expert=expert, **settings)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def expert_action(command: np.ndarray, actions: ActionMap, action_space: str,
                  mask: np.ndarray | None = None) -> np.ndarray | int:
    """The env action closest to a baseline's body-frame ``command``: the box action, or the
    nearest grid cell among those ``mask`` allows (distance in the normalized command)."""
    if action_space != 'discrete':
        return actions.velocity_to_box(command).astype(np.float32)
    index = int(actions.velocity_to_discrete(command))
    if mask is None or mask[index]:
        return index
    scale = actions.high - actions.low
    dist = np.linalg.norm((actions.grid - np.clip(command, actions.low, actions.high)) / scale,
                          axis=1)
    return int(np.argmin(np.where(mask, dist, np.inf)))


@dataclass(frozen=True)
class Demonstrations:
    """Expert steps: observations (dict of arrays), actions, masks, discounted returns."""

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    masks: np.ndarray | None
    returns: np.ndarray
    episodes: int
    successes: int

    def __len__(self) -> int:
        return len(self.actions)


def aggregate(parts: Sequence[Demonstrations]) -> Demonstrations:
    """The steps of all ``parts`` in order (DAgger's aggregated dataset); episodes and
    successes add up."""
    if len(parts) == 1:
        return parts[0]
    return Demonstrations(
        obs={key: np.concatenate([p.obs[key] for p in parts]) for key in parts[0].obs},
        actions=np.concatenate([p.actions for p in parts]),
        masks=(None if parts[0].masks is None
               else np.concatenate([p.masks for p in parts])),
        returns=np.concatenate([p.returns for p in parts]),
        episodes=sum(p.episodes for p in parts), successes=sum(p.successes for p in parts))


def split_latest(demos: Demonstrations, share: float) -> tuple[Demonstrations, Demonstrations]:
    """(fit, held out): the latest ``share`` of ``demos``' steps held out (the steps are in
    time order, the envs interleaved, so the held-out ones are mostly other episodes' than the
    fit's); the episode counts stay with the fit part."""
    cut = len(demos) - round(share * len(demos))

    def part(sl: slice, episodes: int, successes: int) -> Demonstrations:
        return Demonstrations(obs={k: v[sl] for k, v in demos.obs.items()},
                              actions=demos.actions[sl],
                              masks=None if demos.masks is None else demos.masks[sl],
                              returns=demos.returns[sl], episodes=episodes, successes=successes)

    return (part(slice(0, cut), demos.episodes, demos.successes),
            part(slice(cut, len(demos)), 0, 0))


def discounted_returns(rewards: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    """(T, N) per-env streams -> (T, N) returns sum_k gamma^k r_{t+k} up to each episode's end
    (NaN after the last finished episode of a stream, where the return is unknown)."""
    out = np.full(rewards.shape, np.nan)
    running = np.full(rewards.shape[1], np.nan)
    for t in range(len(rewards) - 1, -1, -1):
        running = np.where(dones[t], rewards[t], rewards[t] + gamma * running)
        out[t] = running
    return out


def collect_demonstrations(venv: VecEnv, warm: WarmStart, gamma: float,
                           progress: bool = True, *,
                           policy: ActorCriticPolicy | MaskableActorCriticPolicy | None = None,
                           beta: float = 1.0, steps: int | None = None,
                           rng: np.random.Generator | None = None) -> Demonstrations:
    """Run ``venv`` for ``steps`` (default ``warm.steps``) env steps in all, every step
    labelled with the expert's action. Without ``policy`` the expert drives every env; with
    it (a DAgger student), each env executes the expert's action with probability ``beta``,
    else the student's deterministic (masked) one, drawn from ``rng``. Episodes, successes and
    returns are those of the executed stream (the mixture's); steps after a stream's last
    finished episode are dropped (their return is unknown)."""
    if policy is not None and rng is None:
        raise ValueError('a student-driven collection needs a seeded rng')
    n = venv.num_envs
    (config,) = venv.get_attr('config', [0])
    action_space, actions = config.action_space, config.actions
    obs_steps, act_steps, mask_steps, rewards, dones = [], [], [], [], []
    episodes = successes = 0
    obs = venv.reset()
    horizon = -(-(warm.steps if steps is None else steps) // n)
    desc = (f'demonstrations ({warm.expert})' if policy is None
            else f'DAgger ({warm.expert} labels, beta {beta:.3g})')
    for _ in tqdm(range(horizon), desc=desc, unit='step', unit_scale=n, disable=not progress):
        commands = venv.env_method('baseline_command', warm.expert)
        masks = (np.stack(venv.env_method('action_masks')) if action_space == 'discrete'
                 else None)
        acts = np.array([expert_action(c, actions, action_space,
                                       None if masks is None else masks[i])
                         for i, c in enumerate(commands)])
        executed = (acts if policy is None
                    else mixed_actions(policy, obs, acts, masks, beta, rng))
        obs_steps.append(obs)
        act_steps.append(acts)
        if masks is not None:
            mask_steps.append(masks)
        obs, reward, done, infos = venv.step(executed)
        rewards.append(reward)
        dones.append(done)
        episodes += int(done.sum())
        successes += sum(bool(info.get('is_success')) for info, d in zip(infos, done,
                                                                          strict=True) if d)
    returns = discounted_returns(np.array(rewards), np.array(dones), gamma)
    keep = ~np.isnan(returns)  # (T, N)
    flat = keep.reshape(-1)

    def flatten(steps: list[np.ndarray]) -> np.ndarray:  # (T, N, ...) -> (kept T*N, ...)
        array = np.stack(steps)
        return array.reshape(-1, *array.shape[2:])[flat]

    return Demonstrations(
        obs={key: flatten([o[key] for o in obs_steps]) for key in obs_steps[0]},
        actions=flatten(act_steps),
        masks=flatten(mask_steps) if mask_steps else None,
        returns=returns.reshape(-1)[flat].astype(np.float32),
        episodes=episodes, successes=successes)


def mixed_actions(policy: ActorCriticPolicy | MaskableActorCriticPolicy,
                  obs: dict[str, np.ndarray], expert: np.ndarray, masks: np.ndarray | None,
                  beta: float, rng: np.random.Generator) -> np.ndarray:
    """Per env, the ``expert`` action with probability ``beta``, else the student's
    deterministic action (masked for a maskable policy, as ``sb3_contrib`` predicts)."""
    from_expert = rng.random(len(expert)) < beta
    if from_expert.all():
        return expert
    kwargs = ({'action_masks': masks}
              if masks is not None and isinstance(policy, MaskableActorCriticPolicy) else {})
    own, _ = policy.predict(obs, deterministic=True, **kwargs)
    return np.where(from_expert.reshape(-1, *[1] * (expert.ndim - 1)), expert,
                    own.astype(expert.dtype))


def behaviour_clone(policy: ActorCriticPolicy | MaskableActorCriticPolicy,
                    demos: Demonstrations, warm: WarmStart, seed: int,
                    progress: bool = True,
                    held_out: Demonstrations | None = None) -> list[dict[str, float]]:
    """Fit ``policy`` to the demonstrations: minimise -log pi(a_expert | o) (masked) +
    value_weight * (V(o) - G)^2 with Adam; returns the per-epoch mean losses, the last epoch's
    with the ``imitation_score``. With ``held_out`` steps (not empty), every epoch is scored
    on them too (``held_out_*``), the weights of the best epoch are kept (the first best;
    ``chosen_epoch`` in the last entry) and, with ``warm.patience``, the cloning stops once
    that many epochs in a row have not beaten it."""
    if not isinstance(policy, ActorCriticPolicy | MaskableActorCriticPolicy):
        raise ValueError(f'warm start needs an actor-critic policy, got {type(policy).__name__}')
    if len(demos) == 0:
        raise ValueError('no demonstration step has a known return: raise warm_start.steps')
    device = policy.device
    obs = {k: th.as_tensor(v, device=device) for k, v in demos.obs.items()}
    actions = th.as_tensor(demos.actions, device=device)
    masks = (th.as_tensor(demos.masks, device=device)
             if demos.masks is not None and isinstance(policy, MaskableActorCriticPolicy)
             else None)
    returns = th.as_tensor(demos.returns, device=device)
    optimizer = th.optim.Adam(policy.parameters(), lr=warm.learning_rate)
    generator = th.Generator().manual_seed(seed)
    history: list[dict[str, float]] = []
    watch = held_out is not None and len(held_out) > 0
    best: tuple[float, int, dict[str, th.Tensor]] | None = None  # (loss, epoch, weights)
    policy.set_training_mode(True)
    for epoch in tqdm(range(warm.epochs), desc='behaviour cloning', unit='epoch',
                      disable=not progress):
        order = th.randperm(len(demos), generator=generator)
        totals = np.zeros(2)
        for start in range(0, len(demos), warm.batch_size):
            idx = order[start:start + warm.batch_size]
            kwargs = {} if masks is None else {'action_masks': masks[idx]}
            values, log_prob, _ = policy.evaluate_actions(
                {k: v[idx] for k, v in obs.items()}, actions[idx], **kwargs)
            nll = -log_prob.mean()
            value_loss = th.nn.functional.mse_loss(values.flatten(), returns[idx])
            loss = nll + warm.value_weight * value_loss
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            totals += np.array([nll.item(), value_loss.item()]) * len(idx)
        history.append({'epoch': epoch, 'nll': float(totals[0]) / len(demos),
                        'value_mse': float(totals[1]) / len(demos)})
        if watch:
            policy.set_training_mode(False)
            score = imitation_score(policy, held_out)
            policy.set_training_mode(True)
            history[-1].update({f'held_out_{key}': value for key, value in score.items()})
            loss = -score['agreement'] if 'agreement' in score else score['mean_max_abs_error']
            if best is None or loss < best[0]:
                best = (loss, epoch, copy.deepcopy(policy.state_dict()))
            elif warm.patience and epoch - best[1] >= warm.patience:
                break
    policy.set_training_mode(False)
    if best is not None:
        policy.load_state_dict(best[2])
        history[-1]['chosen_epoch'] = best[1]
    history[-1].update(imitation_score(policy, demos))
    return history


def imitation_score(policy: ActorCriticPolicy | MaskableActorCriticPolicy,
                    demos: Demonstrations) -> dict[str, float]:
    """How closely the deterministic policy does what the expert did: the share of equal
    actions (discrete) or the mean of the largest per-component error (continuous)."""
    discrete = demos.masks is not None
    maskable = discrete and isinstance(policy, MaskableActorCriticPolicy)
    errors = []
    with th.no_grad():
        for start in range(0, len(demos), 4096):
            sl = slice(start, start + 4096)
            obs = {k: th.as_tensor(v[sl], device=policy.device) for k, v in demos.obs.items()}
            kwargs = {'action_masks': demos.masks[sl]} if maskable else {}
            mode = policy.get_distribution(obs, **kwargs).mode().cpu().numpy()
            errors.append(mode != demos.actions[sl] if discrete
                          else np.abs(mode - demos.actions[sl]).max(-1))
    errors = np.concatenate(errors).astype(np.float64)
    if discrete:
        return {'agreement': float(1.0 - errors.mean())}
    return {'mean_max_abs_error': float(errors.mean())}


def dagger(policy: ActorCriticPolicy | MaskableActorCriticPolicy, venv: VecEnv,
           warm: WarmStart, gamma: float, seed: int,
           progress: bool = True) -> list[dict[str, Any]]:
    """Behaviour cloning followed by ``warm.dagger_rounds`` DAgger rounds (Ross et al. 2011).
    Round 0 clones ``warm.steps`` of the expert's own driving (``behaviour_clone``, seed
    ``seed``). Round k = 1, 2, ... collects ``warm.round_steps`` more, driven by the mixture
    that executes the expert's action with probability ``warm.dagger_beta ** k`` and the
    student's otherwise (mixing seeded by ``(seed, k)``), all labelled by the expert; the
    policy is then cloned again (from its current weights, a fresh optimizer, seed
    ``seed + k``) on the aggregate of every round so far. With ``warm.holdout``, the latest
    share of each round's steps is held out of the fit (``split_latest``) and every cloning
    chooses its epoch on all rounds' held-out steps so far (``behaviour_clone``). Returns
    per-round statistics: ``student_*`` is the policy's score on the round's new data
    (all of it) before that round's cloning, ``epochs`` that cloning's per-epoch losses, the
    rest of the last epoch as top level; ``dataset_steps`` counts the fitted steps."""
    rounds, parts, held = [], [], []
    for k in range(warm.dagger_rounds + 1):
        beta, steps = (warm.dagger_beta ** k, warm.round_steps) if k else (1.0, warm.steps)
        new = collect_demonstrations(
            venv, warm, gamma, progress, steps=steps, beta=beta,
            policy=policy if k else None, rng=np.random.default_rng([seed, k]))
        before = imitation_score(policy, new) if len(new) else {}
        fit, out = split_latest(new, warm.holdout)
        parts.append(fit)
        held.append(out)
        data = aggregate(parts)
        history = behaviour_clone(policy, data, warm, seed + k, progress,
                                  held_out=aggregate(held) if warm.holdout else None)
        rounds.append({'round': k, 'beta': beta, 'env_steps': -(-steps // venv.num_envs)
                       * venv.num_envs, 'steps': len(new), 'dataset_steps': len(data),
                       'held_out_steps': sum(len(h) for h in held),
                       'episodes': new.episodes, 'successes': new.successes,
                       **{f'student_{key}': value for key, value in before.items()},
                       **cloning_summary(history), 'epochs': history})
    return rounds


def cloning_summary(history: list[dict[str, float]]) -> dict[str, float]:
    """The last epoch's losses and training scores of a ``behaviour_clone`` history, with,
    when it chose an epoch on held-out steps, that epoch's held-out scores."""
    out = {key: value for key, value in history[-1].items()
           if key != 'epoch' and not key.startswith('held_out_')}
    if 'chosen_epoch' in out:
        out.update({key: value for key, value in history[out['chosen_epoch']].items()
                    if key.startswith('held_out_')})
    return out
