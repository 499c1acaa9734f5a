#!/usr/bin/env python3
"""Time per gradient update, regularized vs plain, for the eleven SB3 / sb3-contrib algorithms.

For each algorithm two models are built on the same toy env (hydro_nav_policy.toy_env) with
realistic sizes (features 2*64 + 10, K = 8 pedestrians): the upstream class ("plain") and the
regularized class with the default HydroRegConfig ("reg"). Buffers are filled first; then
``train()`` is timed for both, interleaved (alternating which goes first) over ``--repeats``,
and the median per gradient update is reported with the ratio reg / plain. Writes
``results/bench_regularization.json`` (command, config, git revision, numbers).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from statistics import median

import torch as th
from tqdm import tqdm

from hydro_msgs_py.provenance import git_revision
from hydro_nav_policy.algorithms import ALGORITHMS, UPSTREAM
from hydro_nav_policy.hydro_obs import HydroCombinedExtractor, HydroObsLayout
from hydro_nav_policy.regularization import HydroRegConfig
from hydro_nav_policy.toy_env import ToyHydroEnv

ROOT = Path(__file__).resolve().parents[1]
OFF_POLICY = {"dqn", "qrdqn", "sac", "tqc", "td3", "ddpg"}
DISCRETE = {"dqn", "qrdqn", "maskable_ppo"}


def algo_kwargs(name: str, args: argparse.Namespace) -> tuple[dict, int]:
    """Constructor kwargs and the number of gradient updates one train() call makes."""
    if name in OFF_POLICY:
        kw = dict(learning_starts=args.buffer, batch_size=args.off_batch, buffer_size=args.buffer,
                  policy_kwargs=dict(net_arch=[256, 256]))
        if name == "td3":
            kw["policy_delay"] = 1  # time the actor update every step (its worst case)
        if name == "qrdqn":
            kw["policy_kwargs"]["n_quantiles"] = args.n_quantiles
        return kw, args.gradient_steps
    net = dict(net_arch=[64, 64])
    if name == "a2c":
        return dict(n_steps=args.on_batch, policy_kwargs=net), 1
    if name == "trpo":
        return dict(n_steps=args.n_steps, batch_size=args.n_steps, n_critic_updates=1,
                    policy_kwargs=net), 1
    updates = args.n_steps // args.on_batch
    kw = dict(n_steps=args.n_steps, batch_size=args.on_batch, n_epochs=1, policy_kwargs=net)
    if name == "recurrent_ppo":
        kw["policy_kwargs"] = {**net, "lstm_hidden_size": 64}
    return kw, updates


def build(name: str, regularized: bool, args: argparse.Namespace):
    """A model whose buffer is full and ready for train()."""
    layout = HydroObsLayout(args.k)
    env = ToyHydroEnv(n_features=args.features, discrete=name in DISCRETE, layout=layout)
    kw, updates = algo_kwargs(name, args)
    kw["policy_kwargs"] = {**kw["policy_kwargs"],
                           "features_extractor_class": HydroCombinedExtractor}
    policy = "MultiInputLstmPolicy" if name == "recurrent_ppo" else "MultiInputPolicy"
    if regularized:
        model = ALGORITHMS[name](policy, env, seed=args.seed,
                                 hydro_reg=HydroRegConfig(k_pedestrians=args.k), **kw)
    else:
        model = UPSTREAM[name](policy, env, seed=args.seed, **kw)
    model.learn(args.buffer if name in OFF_POLICY else kw["n_steps"])  # fills the buffer
    return model, updates


def train_calls(model, name: str, args: argparse.Namespace, calls: int) -> float:
    """Seconds per train() call, averaged over ``calls`` consecutive calls."""
    t0 = time.perf_counter()
    for _ in range(calls):
        if name in OFF_POLICY:
            model.train(gradient_steps=args.gradient_steps, batch_size=args.off_batch)
        else:
            model.train()
    return (time.perf_counter() - t0) / calls



def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS), choices=list(ALGORITHMS))
    p.add_argument("--repeats", type=int, default=21, help="interleaved timing repeats")
    p.add_argument("--warmup", type=int, default=2, help="untimed train() calls per model")
    p.add_argument("--min-sample-s", type=float, default=0.03,
                   help="each timed sample repeats train() for at least about this long")
    p.add_argument("--features", type=int, default=2 * 64 + 10, help="visible feature size")
    p.add_argument("--k", type=int, default=8, help="pedestrians in the hydro key")
    p.add_argument("--off-batch", type=int, default=256, help="off-policy batch size")
    p.add_argument("--on-batch", type=int, default=64, help="on-policy minibatch size")
    p.add_argument("--n-steps", type=int, default=512, help="on-policy rollout length")
    p.add_argument("--gradient-steps", type=int, default=10, help="off-policy steps per call")
    p.add_argument("--n-quantiles", type=int, default=50, help="QR-DQN quantiles")
    p.add_argument("--buffer", type=int, default=1000, help="replay transitions collected")
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=ROOT / "results" / "bench_regularization.json")
    args = p.parse_args()
    th.set_num_threads(args.threads)

    rows = []
    for name in tqdm(args.algorithms, desc="algorithms"):
        plain, updates = build(name, False, args)
        reg, _ = build(name, True, args)
        times: dict[str, list[float]] = {"plain": [], "reg": []}
        first = [train_calls(m, name, args, args.warmup) for m in (plain, reg)]
        calls = max(1, round(args.min_sample_s / min(first)))  # calls per timed sample
        for r in range(args.repeats):
            order = [("plain", plain), ("reg", reg)][:: 1 if r % 2 == 0 else -1]
            for label, model in order:
                times[label].append(train_calls(model, name, args, calls) / updates)
        row = {
            "algorithm": name,
            "upstream": UPSTREAM[name].__name__,
            "action_space": "Discrete" if name in DISCRETE else "Box",
            "updates_per_call": updates,
            "calls_per_sample": calls,
            "plain_ms": 1e3 * median(times["plain"]),
            "reg_ms": 1e3 * median(times["reg"]),
            "plain_all_ms": [1e3 * t for t in times["plain"]],
            "reg_all_ms": [1e3 * t for t in times["reg"]],
        }
        row["ratio"] = row["reg_ms"] / row["plain_ms"]
        # Robust to load that drifts during the run: median of the per-repeat ratios.
        row["ratio_paired_median"] = median(
            r / p for r, p in zip(times["reg"], times["plain"], strict=True))
        row["overhead_us"] = 1e3 * (row["reg_ms"] - row["plain_ms"])
        rows.append(row)

    print(f"\n{'algorithm':<14} {'plain ms/update':>16} {'reg ms/update':>14} {'ratio':>7} "
          f"{'paired':>7} {'overhead us':>12}")
    for row in rows:
        print(f"{row['algorithm']:<14} {row['plain_ms']:>16.3f} {row['reg_ms']:>14.3f} "
              f"{row['ratio']:>7.3f} {row['ratio_paired_median']:>7.3f} "
              f"{row['overhead_us']:>12.1f}")
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    result = {
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "git_revision": git_revision(),
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        "hydro_reg": HydroRegConfig(k_pedestrians=args.k).to_dict(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "torch": th.__version__, "torch_threads": th.get_num_threads(),
                    "load_average_1_5_15": os.getloadavg()},
        "note": "median seconds per gradient update over interleaved repeats (order alternates); "
                "reg = regularized class with the default HydroRegConfig, plain = upstream "
                "class, same sizes and seed; ratio = reg/plain medians, ratio_paired_median = "
                "median of per-repeat ratios; the machine is shared (see load average)",
        "results": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
