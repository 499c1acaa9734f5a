#!/usr/bin/env python3
"""Closed-loop latency of the policy node against a raw rclpy ping-pong, and lockstep steps/s.

Latency: this process plays the simulator. At ``--rate`` Hz it publishes one observation (the
contract's sensor topics, frames of a real ``SimSession`` with the configured image sizes)
and times until the policy node's TwistStamped ``/cmd_vel`` for that stamp arrives. After each
answer it sends a ping (a ``sensor_msgs/Image`` of the camera's size) to a plain rclpy echo
process and times the pong: the same machine, the same moment, the same transport. Reported:
median and p99 of both, and their ratio (issue 7's target: median <= 2x the ping-pong).

Throughput: ``sim_node`` in lockstep + ``policy_node`` run ``--episodes`` episodes; steps/s
from the ``/sim/step`` arrival times seen here. Run inside the workspace environment
(``source scripts/env.sh``); writes ``results/bench_latency.json`` (command, config, git rev).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from results_io import REPO, write_results
from tqdm import tqdm

from hydro_crowd_sim.core.reward import RewardConfig
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.session import SimSession, scenario_for
from hydro_crowd_sim.core.sim import SimConfig
from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.qos import qos_for

PING, PONG = '/bench/ping', '/bench/pong'
PING_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
ECHO = f'''
import rclpy
from rclpy.node import Node
from hydro_msgs_py.backend import RclpyBackend
from rclpy.qos import QoSProfile, ReliabilityPolicy
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
Image = RclpyBackend.message_class('sensor_msgs/msg/Image')
rclpy.init()
node = Node('bench_echo')
pub = node.create_publisher(Image, {PONG!r}, qos)
node.create_subscription(Image, {PING!r}, pub.publish, qos)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
'''


def percentiles(values: list[float]) -> dict[str, float]:
    """Median and p99 in milliseconds."""
    arr = np.asarray(values) * 1e3
    return {'median_ms': float(np.median(arr)), 'p99_ms': float(np.percentile(arr, 99)),
            'mean_ms': float(arr.mean()), 'samples': len(values)}


def wait(node: Node, done, timeout: float) -> bool:
    """Spin until ``done()`` or ``timeout`` s; whether it is done."""
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.01)
    return True


def spin_until(node: Node, done, timeout: float, what: str) -> None:
    if not wait(node, done, timeout):
        raise SystemExit(f'bench_latency: timed out waiting for {what}')


def start(argv: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(argv, stdout=log.open('w'), stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Bench(Node):
    """Publishes observations and pings, times the answers."""

    def __init__(self) -> None:
        super().__init__('bench_latency')
        self.pubs = {t: self.create_publisher(RclpyBackend.message_class(topics.BY_NAME[t].type),
                                              t, qos_for(t))
                     for t in (topics.PEDESTRIANS, topics.BOXES, topics.CAMERA_SEMANTIC,
                               topics.BEV_SEMANTIC, topics.ODOM, topics.GOAL_POSE)}
        image = RclpyBackend.message_class('sensor_msgs/msg/Image')
        self.ping = self.create_publisher(image, PING, PING_QOS)
        self.answers: dict[int, float] = {}
        self.pong_at: float | None = None
        self.steps: list[float] = []
        self.create_subscription(RclpyBackend.message_class('geometry_msgs/msg/TwistStamped'),
                                 topics.CMD_VEL, self.on_command, qos_for(topics.CMD_VEL))
        self.create_subscription(image, PONG, self.on_pong, PING_QOS)
        self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[topics.SIM_STEP].type),
                                 topics.SIM_STEP, lambda _: self.steps.append(time.perf_counter()),
                                 qos_for(topics.SIM_STEP))

    def on_command(self, msg) -> None:
        self.answers[convert.time_to_stamp(msg.header.stamp)] = time.perf_counter()

    def on_pong(self, _msg) -> None:
        self.pong_at = time.perf_counter()

    def observation_messages(self, snap, stamp: int) -> list[tuple[object, object]]:
        """(publisher, message) of the sensor topics of ``snap`` restamped with ``stamp``,
        odometry last (built before the clock starts: the simulator's own cost is not the
        loop's latency)."""
        p, peds = self.pubs, replace(snap.pedestrians, stamp_ns=stamp)
        fpv, bev = replace(snap.fpv, stamp_ns=stamp), replace(snap.bev, stamp_ns=stamp)
        return [(p[topics.PEDESTRIANS], convert.pedestrians_to_pose_array(peds)),
                (p[topics.BOXES], convert.pedestrians_to_markers(peds)),
                (p[topics.CAMERA_SEMANTIC], convert.image_to_msg(fpv)),
                (p[topics.BEV_SEMANTIC], convert.image_to_msg(bev)),
                (p[topics.ODOM], convert.odometry_to_msg(replace(snap.odometry, stamp_ns=stamp)))]

    def drop_sensor_publishers(self) -> None:
        """End the latency phase (the lockstep simulator publishes these topics next)."""
        for pub in self.pubs.values():
            self.destroy_publisher(pub)
        self.pubs = {}


def measure_latency(node: Bench, snaps: list, rate: float, samples: int, warmup: int
                    ) -> tuple[list[float], list[float], int]:
    """(policy round trips, ping-pong round trips) in seconds, interleaved one by one, and
    the number of observations that got no answer within a second (best-effort losses)."""
    ping_msg = convert.image_to_msg(snaps[0].fpv)
    policy, pingpong, lost = [], [], 0
    period = 1.0 / rate
    next_at = time.perf_counter()
    k = 0
    bar = tqdm(total=samples + warmup, desc='latency', unit='obs')
    while len(policy) < samples:
        while time.perf_counter() < next_at:
            rclpy.spin_once(node, timeout_sec=max(0.0, next_at - time.perf_counter()))
        next_at += period
        k += 1
        stamp = k * 1_000_000
        messages = node.observation_messages(snaps[k % len(snaps)], stamp)
        sent = time.perf_counter()
        for pub, msg in messages:
            pub.publish(msg)
        if not wait(node, lambda s=stamp: s in node.answers, 1.0):
            lost += bar.n >= warmup  # before the first answers: discovery, not a loss
            next_at = time.perf_counter()
            continue
        node.pong_at = None
        ping_sent = time.perf_counter()
        node.ping.publish(ping_msg)
        spin_until(node, lambda: node.pong_at is not None, 10.0, 'the pong')
        bar.update()
        if bar.n > warmup:
            policy.append(node.answers[stamp] - sent)
            pingpong.append(node.pong_at - ping_sent)
    bar.close()
    return policy, pingpong, lost


def tiny_model_path(folder: Path) -> Path:
    from hydro_nav_policy.env import EnvConfig
    from hydro_nav_policy.tiny_model import make_tiny_model

    return make_tiny_model(folder, EnvConfig(scenario_set=None, env='open', path_type='circle',
                                             density=12, action_space='continuous'))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--model', type=Path, default=None,
                        help='policy model (.zip + sidecar); default: a tiny one built here')
    parser.add_argument('--env', default='open', help='scenario env (1, 2, 3, open)')
    parser.add_argument('--path-type', default='circle')
    parser.add_argument('--density', type=float, default=12.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--pedestrian-range', type=float, default=0.0,
                        help='publish only the pedestrians within this many m (0 = everyone)')
    parser.add_argument('--rate', type=float, default=10.0, help='control rate, Hz')
    parser.add_argument('--samples', type=int, default=300)
    parser.add_argument('--warmup', type=int, default=20)
    parser.add_argument('--episodes', type=int, default=3, help='lockstep episodes')
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'bench_latency.json')
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix='bench_latency_'))
    model = args.model or tiny_model_path(work / 'model')
    env = int(args.env) if args.env.isdigit() else args.env
    scenario, density = scenario_for(env, args.path_type, args.density, 0.1, args.seed)
    session = SimSession(scenario, SimConfig(dt=0.1, density=density), RewardConfig(),
                         SemanticSensors(scenario, SensorsConfig.load()),
                         pedestrian_range=args.pedestrian_range or None)
    snaps = [session.reset(args.seed)]
    for _ in range(49):
        snaps.append(session.step(np.array([0.5, 0.0, 0.1])))
    scenario_args = ['-p', f'env:={args.env}', '-p', f'path_type:={args.path_type}',
                     '-p', f'density:={args.density}',
                     '-p', f'pedestrian_range:={args.pedestrian_range}']
    policy_cmd = [shutil.which('policy_node') or 'policy_node', '--ros-args',
                  '-p', f'model:={model}', '-p', 'cmd_stamped:=true', '-p', 'mode:=event']
    lockstep_policy = [*policy_cmd, '-p', 'reliable_inputs:=true']
    rclpy.init()
    node = Bench()
    procs = []
    try:
        procs.append(start([sys.executable, '-c', ECHO], work / 'echo.log'))
        procs.append(start(policy_cmd, work / 'policy.log'))
        spin_until(node, lambda: all(p.get_subscription_count() > 0 for p in node.pubs.values())
                   and node.ping.get_subscription_count() > 0
                   and node.count_publishers(topics.CMD_VEL) > 0
                   and node.count_publishers(PONG) > 0, 120.0, 'the policy and echo nodes')
        node.pubs[topics.GOAL_POSE].publish(convert.goal_to_msg(snaps[0].goal))
        policy, pingpong, lost = measure_latency(node, snaps, args.rate, args.samples,
                                                 args.warmup)
        stop(procs.pop())
        node.drop_sensor_publishers()
        procs.append(start(lockstep_policy, work / 'policy_lockstep.log'))
        node.steps.clear()
        sim = start([shutil.which('sim_node') or 'sim_node', '--ros-args', *scenario_args,
                     '-p', 'timing:=lockstep', '-p', 'cmd_stamped:=true',
                     '-p', f'seed:={args.seed}', '-p', f'episodes:={args.episodes}',
                     '-p', 'wait_step_subscribers:=1'], work / 'sim.log')
        procs.append(sim)
        spin_until(node, lambda: sim.poll() is not None, 600.0, 'the lockstep episodes')
        if sim.returncode != 0:
            raise SystemExit(f'bench_latency: sim_node failed, see {work / "sim.log"}')
    finally:
        for proc in procs:
            stop(proc)
        node.destroy_node()
        rclpy.try_shutdown()
    lat, ping = percentiles(policy), percentiles(pingpong)
    span = node.steps[-1] - node.steps[0]
    throughput = {'steps': len(node.steps), 'seconds': span,
                  'steps_per_s': (len(node.steps) - 1) / span}
    ratio = lat['median_ms'] / ping['median_ms']
    config = {**vars(args), 'model': str(model), 'out': str(args.out),
              'image_sizes': {'fpv': list(snaps[0].fpv.labels.shape),
                              'bev': list(snaps[0].bev.labels.shape)},
              'pedestrians': len(snaps[0].pedestrians), 'cpu_count': os.cpu_count(),
              'load_average': os.getloadavg()}
    write_results(args.out, config, closed_loop_latency={**lat, 'unanswered': lost},
                  ping_pong=ping,
                  median_ratio=ratio, target_met=bool(ratio <= 2.0), lockstep=throughput)
    print(f'closed loop  median {lat["median_ms"]:.2f} ms  p99 {lat["p99_ms"]:.2f} ms  '
          f'({lost} observations unanswered)')
    print(f'ping-pong    median {ping["median_ms"]:.2f} ms  p99 {ping["p99_ms"]:.2f} ms')
    print(f'ratio of medians {ratio:.1f} (target <= 2: {"met" if ratio <= 2 else "NOT met"})')
    print(f'lockstep     {throughput["steps_per_s"]:.1f} steps/s over {len(node.steps)} steps')
    print(f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; results: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
