#!/usr/bin/env python3
"""Evaluate the episodes recorded in a bag: SR, AR, TS and the added metrics, plus a PNG.

Uses the same metric code as scripts/evaluate.py (hydro_nav_policy.metrics); episodes come
from /sim/step, /odom and /crowd/boxes (hydro_nav_policy.bag_episodes). Needs no rclpy.
Writes a JSON results file (command, config, git revision, per-episode rows, aggregate) and
a trajectory plot with the global plans of /plan (dashed; a bag without it: none); prints
the aggregate. A bag without metadata.yaml or MCAP footer (a killed recorder) is evaluated
from its complete chunks, one line (and the results' ``recovered``) saying how much was lost.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np
from results_io import write_results

from hydro_crowd_sim.core.agent import RobotParams
from hydro_msgs_py import convert, topics
from hydro_msgs_py.bag import check_bag, read_bag
from hydro_nav_policy.bag_episodes import episodes_from_bag
from hydro_nav_policy.metrics import PERSONAL_SPACE_M, aggregate, episode_metrics


def plot_trajectories(bag: Path, found, png: Path) -> None:
    """Agent paths (one colour an episode), pedestrians' positions, plans, goals."""
    fig, ax = plt.subplots(figsize=(7, 7))
    for trace, episode in zip(found.traces, found.episode_ids):
        peds = [p for p in trace.ped_xy if len(p)]
        if peds:
            allp = np.concatenate(peds)
            ax.scatter(allp[:, 0], allp[:, 1], s=4, c='0.6', zorder=1)
        ax.plot(trace.agent_xy[:, 0], trace.agent_xy[:, 1], lw=2, zorder=3,
                label=f'episode {episode}: {trace.outcome.name.lower()}')
        ax.plot(*trace.agent_xy[0], 'ko', zorder=4)
    plans = [convert.plan_from_msg(m.msg).poses for m in read_bag(bag, [topics.PLAN])]
    for poses in {p.tobytes(): p for p in plans}.values():
        ax.plot(poses[:, 0], poses[:, 1], '--', lw=1, c='tab:green', zorder=2)
    goals = [convert.goal_from_msg(m.msg).position for m in read_bag(bag, [topics.GOAL_POSE])]
    for g in {tuple(g) for g in goals}:
        ax.plot(*g, marker='*', ms=16, c='tab:green', zorder=4)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m] (odom)')
    ax.set_ylabel('y [m] (odom)')
    ax.set_title(f'{bag.name}: agent paths (grey: pedestrians, dashed: /plan, star: goal)')
    if found.traces:
        ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    Path(png).parent.mkdir(parents=True, exist_ok=True)  # the picture comes before the JSON
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('bag', type=Path, help='rosbag2 folder')
    parser.add_argument('--out', type=Path, default=None,
                        help='results JSON (default: BAG/../evaluation.json)')
    parser.add_argument('--agent-half-width', type=float, default=None,
                        help='agent b_y / 2 in m (default: config/robot.yaml rest_width / 2)')
    parser.add_argument('--personal-space', type=float, default=PERSONAL_SPACE_M,
                        help=f'intrusion clearance in m (default {PERSONAL_SPACE_M})')
    args = parser.parse_args()
    half = args.agent_half_width
    if half is None:
        half = RobotParams.load().rest_width / 2.0
    try:
        recovery = check_bag(args.bag)
        if recovery is not None:
            print(f'[evaluate_bag] recovered: {recovery.line()}')
        found = episodes_from_bag(args.bag, half)
    except ValueError as err:
        print(f'evaluate_bag: {err}', file=sys.stderr)
        return 1
    for episode, reason in found.skipped.items():
        print(f'[evaluate_bag] episode {episode} left out: {reason}')
    if not found.traces:
        print('evaluate_bag: no complete episode in the bag', file=sys.stderr)
        return 1
    per_episode = [episode_metrics(t, args.personal_space) for t in found.traces]
    summary = aggregate(per_episode)
    out = args.out or args.bag.parent / 'evaluation.json'
    png = out.with_suffix('.png')
    plot_trajectories(args.bag, found, png)
    rows = [{'episode': e, **dataclasses.asdict(m)} for e, m in zip(found.episode_ids,
                                                                     per_episode)]
    write_results(out, {'bag': str(args.bag), 'agent_half_width': half,
                        'personal_space': args.personal_space},
                  aggregate=summary, episodes=rows, skipped=found.skipped,
                  recovered=None if recovery is None else recovery.line())
    print(f'[evaluate_bag] {summary["episodes"]} episodes: SR {summary["SR"]:.2f}  '
          f'AR {summary["AR"]:.2f}  TS {summary["TS"]:.1f} decisions '
          f'({summary["TS_s"]:.1f} s)')
    print(f'[evaluate_bag] results: {out}')
    print(f'[evaluate_bag] trajectory plot: {png}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
