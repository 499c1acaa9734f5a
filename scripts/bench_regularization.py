#!/usr/bin/env python3
"""Time per gradient update, regularized vs plain, for the eleven SB3 / sb3-contrib algorithms.

For each algorithm two models are built as we train them: the hyperparameters of
``config/train.yaml`` (net_arch, batch sizes, n_steps, n_epochs, gradient steps, n_envs), the
regularizer of ``config/regularization.yaml`` and the observation size the env really produces
(2 r + 8 from the shipped encoders, K pedestrians in the "hydro" key), on the toy env
(``hydro_nav_policy.toy_env``; same spaces) so that only the
update is timed: the upstream class ("plain") and the regularized class ("reg"). Flags
override the sizes. Buffers are filled first; then ``train()`` is timed for both,
interleaved call by call (alternating which goes first) over ``--repeats`` samples, in
wall-clock and in this thread's CPU time (robust to the shared machine's load), and the
medians per gradient update are reported with the ratio reg / plain. Writes
``results/bench_regularization.json`` (results_io: command, config, git revision).
"""

from __future__ import annotations

import argparse
import functools
import inspect
import math
import os
import platform
import time
from pathlib import Path
from statistics import median
from typing import Any

import torch as th
from results_io import REPO, write_results
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from tqdm import tqdm

from hydro_nav_policy.algorithms import ALGORITHMS, UPSTREAM
from hydro_nav_policy.deployed_policy import observation_layout
from hydro_nav_policy.env import EnvConfig
from hydro_nav_policy.hydro_obs import HydroCombinedExtractor
from hydro_nav_policy.observation import load_sensor_encoders
from hydro_nav_policy.regularization import HydroRegConfig, load_regularization_yaml
from hydro_nav_policy.toy_env import ToyHydroEnv
from hydro_nav_policy.training import TrainConfig

CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}
#: train.yaml hyperparameters the flags can override (None = keep the config's)
SIZE_FLAGS = ("batch_size", "n_steps", "n_epochs", "gradient_steps")


def hyperparams(name: str, config: TrainConfig, args: argparse.Namespace) -> dict[str, Any]:
    """The algorithm's train.yaml hyperparameters with the flags' overrides; the replay buffer
    is cut to ``--buffer`` transitions, all collected before training starts."""
    hp = dict(config.algorithms[name].hyperparams)
    policy_kwargs = dict(hp.get("policy_kwargs") or {})
    if args.net_arch is not None:
        policy_kwargs["net_arch"] = args.net_arch
    hp["policy_kwargs"] = {**policy_kwargs, "features_extractor_class": HydroCombinedExtractor}
    for key in SIZE_FLAGS:
        value = getattr(args, key)
        if value is not None and (key in hp or _accepts(name, key)):
            hp[key] = value
    if issubclass(UPSTREAM[name], OffPolicyAlgorithm):
        hp.update(buffer_size=args.buffer, learning_starts=args.buffer)
    return hp


def _accepts(name: str, key: str) -> bool:
    """Whether the upstream constructor takes ``key``."""
    return key in inspect.signature(UPSTREAM[name].__init__).parameters


def updates_per_call(model: BaseAlgorithm) -> int:
    """Gradient updates one ``train()`` call makes (TRPO, A2C: one policy update)."""
    if isinstance(model, OffPolicyAlgorithm):
        return model.gradient_steps
    if not hasattr(model, "n_epochs"):
        return 1
    return model.n_epochs * math.ceil(model.n_steps * model.n_envs / model.batch_size)


def build(
    name: str, regularized: bool, config: TrainConfig, reg: HydroRegConfig, args: argparse.Namespace
) -> BaseAlgorithm:
    """A model (n_envs toy envs) whose buffer is full and ready for ``train()``."""
    _, action_map = load_regularization_yaml(config.regularization)
    spec = config.algorithms[name]
    env = make_vec_env(
        functools.partial(
            ToyHydroEnv,
            n_features=args.features,
            discrete=spec.action_space == "discrete",
            action_map=action_map,
            layout=reg.layout,
        ),
        n_envs=args.n_envs or config.n_envs,
        seed=args.seed,
    )
    hp = hyperparams(name, config, args)
    if regularized:
        model = ALGORITHMS[name](
            spec.policy, env, seed=args.seed, hydro_reg=reg, action_map=action_map, **hp
        )
    else:
        model = UPSTREAM[name](spec.policy, env, seed=args.seed, **hp)
    steps = args.buffer if isinstance(model, OffPolicyAlgorithm) else model.n_steps * model.n_envs
    model.learn(steps)  # fills the buffer
    return model


def train_calls(model: BaseAlgorithm, calls: int) -> dict[str, float]:
    """Seconds per ``train()`` call on each clock, averaged over ``calls`` consecutive calls."""
    start = {k: clock() for k, clock in CLOCKS.items()}
    for _ in range(calls):
        if isinstance(model, OffPolicyAlgorithm):
            model.train(gradient_steps=model.gradient_steps, batch_size=model.batch_size)
        else:
            model.train()
    return {k: (clock() - start[k]) / calls for k, clock in CLOCKS.items()}


def bench_one(
    name: str, config: TrainConfig, reg: HydroRegConfig, args: argparse.Namespace
) -> dict[str, Any]:
    """Interleaved timing of the plain and the regularized model of one algorithm."""
    models = {
        "plain": build(name, False, config, reg, args),
        "reg": build(name, True, config, reg, args),
    }
    updates = updates_per_call(models["plain"])
    for m in models.values():
        train_calls(m, args.warmup)
    one_call = min(train_calls(m, 1)["wall"] for m in models.values())  # warm, untimed
    calls = max(1, round(args.min_sample_s / one_call))  # calls per arm and timed sample
    times: dict[str, dict[str, list[float]]] = {c: {"plain": [], "reg": []} for c in CLOCKS}
    for r in range(args.repeats):
        # one sample per arm: ``calls`` train() calls each, alternating call by call, so that
        # both arms meet the same load; which arm opens the sample alternates
        total = {c: {"plain": 0.0, "reg": 0.0} for c in CLOCKS}
        for _ in range(calls):
            for label in ("plain", "reg")[:: 1 if r % 2 == 0 else -1]:
                for clock, seconds in train_calls(models[label], 1).items():
                    total[clock][label] += seconds
        for clock, arms in total.items():
            for label, seconds in arms.items():
                times[clock][label].append(seconds / (calls * updates))
    row: dict[str, Any] = {
        "algorithm": name,
        "upstream": UPSTREAM[name].__name__,
        "action_space": config.algorithms[name].action_space,
        "net_arch": models["plain"].policy_kwargs.get("net_arch"),
        "batch_size": getattr(models["plain"], "batch_size", None),
        "updates_per_call": updates,
        "calls_per_sample": calls,
        "load_average_1min_after": os.getloadavg()[0],
    }
    for clock, t in times.items():
        plain, regd = median(t["plain"]), median(t["reg"])
        row[clock] = {
            "plain_ms": 1e3 * plain,
            "reg_ms": 1e3 * regd,
            "ratio": regd / plain,
            # robust to load that drifts during the run: median of the per-repeat ratios
            "ratio_paired_median": median(r / p for r, p in zip(t["reg"], t["plain"], strict=True)),
            "overhead_us": 1e6 * (regd - plain),
            "plain_all_ms": [1e3 * s for s in t["plain"]],
            "reg_all_ms": [1e3 * s for s in t["reg"]],
        }
    return row


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS), choices=list(ALGORITHMS))
    p.add_argument(
        "--config",
        type=Path,
        default=REPO / "config" / "train.yaml",
        help="training config whose sizes and regularizer are benchmarked",
    )
    p.add_argument("--repeats", type=int, default=31, help="interleaved timing repeats")
    p.add_argument("--warmup", type=int, default=2, help="untimed train() calls per model")
    p.add_argument(
        "--min-sample-s",
        type=float,
        default=0.1,
        help="each timed sample repeats train() for at least about this long",
    )
    p.add_argument(
        "--features",
        type=int,
        default=None,
        help="visible feature size (default: what the env's encoders produce)",
    )
    p.add_argument(
        "--net-arch",
        type=int,
        nargs="+",
        default=None,
        help="hidden layers of every algorithm (default: train.yaml's)",
    )
    p.add_argument(
        "--batch-size", type=int, default=None, help="minibatch size (default: train.yaml's)"
    )
    p.add_argument("--n-steps", type=int, default=None, help="on-policy rollout length per env")
    p.add_argument("--n-epochs", type=int, default=None, help="PPO-family epochs per train()")
    p.add_argument(
        "--gradient-steps", type=int, default=None, help="off-policy updates per train()"
    )
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: train.yaml's)")
    p.add_argument("--buffer", type=int, default=1000, help="replay transitions collected")
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=REPO / "results" / "bench_regularization.json")
    args = p.parse_args()
    th.set_num_threads(args.threads)
    config = TrainConfig.load(args.config)
    reg, _ = load_regularization_yaml(config.regularization)
    if args.features is None:
        env_config = EnvConfig.load(config.env)
        encoders = load_sensor_encoders(env_config.fpv_encoder, env_config.bev_encoder)
        args.features = observation_layout(encoders, env_config).size
    load_before = os.getloadavg()

    rows = [bench_one(name, config, reg, args) for name in tqdm(args.algorithms, desc="algorithms")]

    print(
        f"\n{'algorithm':<14} {'plain ms':>9} {'reg ms':>8} {'ratio':>6} {'paired':>7} "
        f"{'cpu ratio':>9} {'cpu paired':>10} {'overhead us':>11} {'load':>5}"
    )
    for row in rows:
        w, c = row["wall"], row["cpu"]
        print(
            f"{row['algorithm']:<14} {w['plain_ms']:>9.3f} {w['reg_ms']:>8.3f} "
            f"{w['ratio']:>6.3f} {w['ratio_paired_median']:>7.3f} {c['ratio']:>9.3f} "
            f"{c['ratio_paired_median']:>10.3f} {w['overhead_us']:>11.1f} "
            f"{row['load_average_1min_after']:>5.2f}"
        )
    load_after = os.getloadavg()
    print(f"load average (1, 5, 15 min): before {load_before}, after {load_after}")
    write_results(
        args.out,
        {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        hydro_reg=reg.to_dict(),
        host={
            "platform": platform.platform(),
            "cpu_count": os.cpu_count(),
            "torch": th.__version__,
            "torch_threads": th.get_num_threads(),
            "load_average_1_5_15_before": load_before,
            "load_average_1_5_15_after": load_after,
        },
        note="median seconds per gradient update over repeats; in each repeat the two arms' "
        "train() calls alternate call by call (which arm opens alternates), "
        "on two clocks: wall (perf_counter) and cpu (this thread's CPU time, which the "
        "shared machine's other processes disturb less); reg = regularized class with "
        "config/regularization.yaml, plain = upstream class, same train.yaml sizes and "
        "seed; ratio = reg/plain medians, ratio_paired_median = median of per-repeat "
        "ratios; the machine is shared (see the load averages)",
        results=rows,
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
