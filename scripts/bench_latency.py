#!/usr/bin/env python3
"""Closed-loop latency of the policy node against rclpy peers, lockstep steps/s, a large crowd.

Latency: the policy node runs ``--model`` (default: the shipped ``models/default_policy/``).
This process plays the simulator. At ``--rate`` Hz it publishes one observation (the
contract's sensor topics, frames of a real ``SimSession`` with the configured image sizes, the
pedestrian topics as CDR bytes as ``sim_node`` sends them) and times until the policy node's
TwistStamped ``/cmd_vel`` for that stamp arrives. Interleaved with each one, on the same
machine at the same moment over the same transport, two peers (processes of this script):

- ``ping``: a raw rclpy ping-pong of a small message (a TwistStamped, the command's size);
  issue 7's target is a closed-loop median <= 2x its median;
- ``observation``: the same five observation messages (same sizes, types and QoS, under
  ``/bench_echo``) to a node that subscribes as the policy node does and answers a
  TwistStamped once all five of a stamp are in: the transport floor of the loop, no decoding
  and no network.

The peers start once the policy's ``/hydro/prediction`` for the stamp is in (it publishes
v_hat after the command; at most ``SETTLE`` s): they never share the CPU with its work.

Decision compute: the policy node's work on one observation (``DeployedPolicy``: the policy
input i^t with both encoders, then the action), in this process on the same frames, timed
back to back ("warm") and after an idle wait of one control period, as the node runs it
("idle"): on this machine the same code is several times slower after an idle wait (caches
refilled), and it is the idle figure the loop pays.

Throughput: ``sim_node`` in lockstep + ``policy_node`` run ``--episodes`` episodes; steps/s
from the ``/sim/step`` arrival times seen here. Large crowd: the same pair on ``--crowd-env``
/ ``--crowd-path`` at ``--crowd-density`` with every pedestrian reported, steps/s over
``--crowd-steps`` steps. Run inside the workspace environment (``source scripts/env.sh``);
writes ``results/bench_latency.json`` (command, config, git rev, load average).
"""

from __future__ import annotations

import argparse
import contextlib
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
from hydro_crowd_sim.core.session import SimSession, parse_env, scenario_for
from hydro_crowd_sim.core.sim import SimConfig
from hydro_msgs_py import cdr, convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.params import robot_box
from hydro_msgs_py.qos import qos_for
from hydro_msgs_py.timing import summary_ms
from hydro_msgs_py.topics import relative

PING, PONG = '/bench/ping', '/bench/pong'
PING_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
ECHO_NS = 'bench_echo'  # the observation peer's namespace
OBS_PONG = 'obs_pong'
STAMPED = 'geometry_msgs/msg/TwistStamped'
PEERS = ('ping', 'observation')
DEFAULT_MODEL = REPO / 'models' / 'default_policy' / 'model.zip'
SETTLE = 0.1  # s: the longest wait for the policy's /hydro/prediction before the peers run


def run_peer(kind: str) -> None:
    """A peer process: ``ping`` echoes each ping; ``observation`` answers each complete
    observation (all five sensor topics of a stamp, subscribed as the policy node does)."""
    from hydro_nav_policy.frame_sync import RAW_KINDS, SENSOR_INPUTS, stamp_of

    rclpy.init()
    stamped = RclpyBackend.message_class(STAMPED)
    if kind == 'ping':
        node = Node('bench_ping')
        pub = node.create_publisher(stamped, PONG, PING_QOS)
        node.create_subscription(stamped, PING, pub.publish, PING_QOS)
    else:
        node = Node('bench_observation', namespace=ECHO_NS)
        pub = node.create_publisher(stamped, OBS_PONG, qos_for(topics.CMD_VEL))
        seen: dict[int, int] = {}

        def on_input(topic: str, msg: object) -> None:
            stamp = stamp_of(topic, msg)
            seen[stamp] = seen.get(stamp, 0) + 1
            if seen[stamp] == len(SENSOR_INPUTS):
                del seen[stamp]
                pub.publish(stamped(header=convert.make_header(stamp, '', convert.RCLPY)))

        for name in SENSOR_INPUTS:
            node.create_subscription(RclpyBackend.message_class(topics.BY_NAME[name].type),
                                     relative(name), lambda m, n=name: on_input(n, m),
                                     qos_for(name), raw=name in RAW_KINDS)
    with contextlib.suppress(KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        rclpy.spin(node)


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


SENSOR_TOPICS = (topics.PEDESTRIANS, topics.BOXES, topics.CAMERA_SEMANTIC, topics.BEV_SEMANTIC,
                 topics.ODOM)


class Bench(Node):
    """Publishes observations and pings, times the answers."""

    def __init__(self) -> None:
        super().__init__('bench_latency')
        stamped = RclpyBackend.message_class(STAMPED)

        def publishers(prefix: str, names: tuple[str, ...]) -> dict[str, object]:
            return {t: self.create_publisher(RclpyBackend.message_class(topics.BY_NAME[t].type),
                                             prefix + t, qos_for(t)) for t in names}

        self.pubs = publishers('', (*SENSOR_TOPICS, topics.GOAL_POSE))
        self.echo_pubs = publishers('/' + ECHO_NS, SENSOR_TOPICS)
        self.ping = self.create_publisher(stamped, PING, PING_QOS)
        self.answers: dict[str, dict[int, float]] = {'policy': {}, 'ping': {}, 'observation': {},
                                                     'prediction': {}}
        self.steps: list[float] = []
        self.crowd_size: int | None = None

        def answer(kind: str):
            return lambda msg: self.answers[kind].__setitem__(
                convert.time_to_stamp(msg.header.stamp), time.perf_counter())

        self.create_subscription(stamped, topics.CMD_VEL, answer('policy'),
                                 qos_for(topics.CMD_VEL))
        self.create_subscription(stamped, PONG, answer('ping'), PING_QOS)
        self.create_subscription(stamped, topics.PREDICTION, answer('prediction'),
                                 qos_for(topics.PREDICTION))
        self.create_subscription(stamped, f'/{ECHO_NS}/{OBS_PONG}', answer('observation'),
                                 qos_for(topics.CMD_VEL))
        self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[topics.SIM_STEP].type),
                                 topics.SIM_STEP, lambda _: self.steps.append(time.perf_counter()),
                                 qos_for(topics.SIM_STEP))
        self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[topics.PEDESTRIANS].type),
                                 topics.PEDESTRIANS, self.on_pedestrians,
                                 qos_for(topics.PEDESTRIANS), raw=True)

    def on_pedestrians(self, data: bytes) -> None:
        """The crowd's size, from the simulator's first message of a lockstep run."""
        if self.crowd_size is None:
            self.crowd_size = len(cdr.read_pose_array(data)[2])

    def connected(self) -> bool:
        """The policy node and both peers are matched."""
        return (all(p.get_subscription_count() > 0
                    for p in (*self.pubs.values(), *self.echo_pubs.values(), self.ping))
                and self.count_publishers(topics.CMD_VEL) > 0
                and self.count_publishers(PONG) > 0
                and self.count_publishers(f'/{ECHO_NS}/{OBS_PONG}') > 0)

    def observation_messages(self, snap, stamp: int) -> list[object]:
        """The sensor messages of ``snap`` restamped with ``stamp`` in ``SENSOR_TOPICS``
        order, odometry last (built before the clock starts: the simulator's own cost is
        not the loop's latency)."""
        peds = replace(snap.pedestrians, stamp_ns=stamp)
        return [convert.pedestrians_to_pose_array_cdr(peds),
                convert.pedestrians_to_markers_cdr(peds),
                convert.image_to_msg(replace(snap.fpv, stamp_ns=stamp)),
                convert.image_to_msg(replace(snap.bev, stamp_ns=stamp)),
                convert.odometry_to_msg(replace(snap.odometry, stamp_ns=stamp))]

    def round_trip(self, kind: str, send, stamp: int, timeout: float) -> float | None:
        """Seconds from ``send()`` to the ``kind`` answer stamped ``stamp`` (None: none
        within ``timeout`` s)."""
        sent = time.perf_counter()
        send()
        if not wait(self, lambda: stamp in self.answers[kind], timeout):
            return None
        return self.answers[kind][stamp] - sent

    def drop_sensor_publishers(self) -> None:
        """End the latency phase (the lockstep simulator publishes these topics next)."""
        for pub in (*self.pubs.values(), *self.echo_pubs.values()):
            self.destroy_publisher(pub)
        self.pubs, self.echo_pubs = {}, {}


def measure_latency(node: Bench, snaps: list, rate: float, samples: int, warmup: int
                    ) -> tuple[dict[str, list[float]], int]:
    """Round trips in seconds of the policy and the two peers, interleaved one by one at
    ``rate`` Hz, and the number of observations the policy did not answer within a second
    (best-effort losses)."""
    times: dict[str, list[float]] = {'policy': [], 'ping': [], 'observation': []}
    lost = 0
    period = 1.0 / rate
    next_at = time.perf_counter()
    k = 0
    bar = tqdm(total=samples + warmup, desc='latency', unit='obs')
    stamped = RclpyBackend.message_class(STAMPED)
    while len(times['policy']) < samples:
        while time.perf_counter() < next_at:
            rclpy.spin_once(node, timeout_sec=max(0.0, next_at - time.perf_counter()))
        next_at += period
        k += 1
        stamp = k * 1_000_000
        messages = node.observation_messages(snaps[k % len(snaps)], stamp)
        ping = stamped(header=convert.make_header(stamp, '', convert.RCLPY))

        def send(pubs: dict[str, object], msgs: list[object] = messages) -> None:
            for topic, msg in zip(SENSOR_TOPICS, msgs):
                pubs[topic].publish(msg)

        policy = node.round_trip('policy', lambda: send(node.pubs), stamp, 1.0)
        if policy is None:
            lost += bar.n >= warmup  # before the first answers: discovery, not a loss
            next_at = time.perf_counter()
            continue
        # the policy publishes v_hat after the command: the peers run once it is done
        wait(node, lambda s=stamp: s in node.answers['prediction'], SETTLE)
        pong = node.round_trip('ping', lambda m=ping: node.ping.publish(m), stamp, 10.0)
        echo = node.round_trip('observation', lambda: send(node.echo_pubs), stamp, 10.0)
        if pong is None or echo is None:
            raise SystemExit('bench_latency: a peer did not answer within 10 s')
        bar.update()
        if bar.n > warmup:
            for kind, value in (('policy', policy), ('ping', pong), ('observation', echo)):
                times[kind].append(value)
    bar.close()
    return times, lost


def decision_compute(model: Path, snaps: list, period: float, samples: int
                     ) -> dict[str, dict[str, float]]:
    """Medians (ms) of the policy input i^t and the action of one decision, warm (back to
    back) and after ``period`` s idle, interleaved sample by sample."""
    import torch as th

    from hydro_nav_policy.deployed_policy import DeployedPolicy, Frames

    th.set_num_threads(1)  # as the policy node (torch_threads)
    policy = DeployedPolicy.load(model, np.array(robot_box()))
    frames = [Frames(s.pedestrians, s.odometry, s.goal, s.fpv, s.bev, s.vehicles, s.plan)
              for s in snaps]
    times = {kind: {'policy_input': [], 'action': []} for kind in ('warm', 'idle')}
    for k in tqdm(range(samples), desc='decision compute', unit='sample'):
        for kind in ('idle', 'warm'):
            if kind == 'idle':
                time.sleep(period)
            t0 = time.perf_counter()
            observation = policy.observer.policy_input(frames[k % len(frames)])
            t1 = time.perf_counter()
            policy.command_of(policy.action(observation))
            t2 = time.perf_counter()
            times[kind]['policy_input'].append(t1 - t0)
            times[kind]['action'].append(t2 - t1)
    return {kind: {part: float(np.median(v) * 1e3) for part, v in parts.items()}
            for kind, parts in times.items()}


def lockstep_run(node: Bench, policy_cmd: list[str], scenario: list[str], work: Path,
                 name: str, episodes: int, steps: int | None) -> dict[str, float]:
    """``sim_node`` in lockstep + ``policy_node`` for ``episodes`` episodes or, given
    ``steps``, until that many steps; steps/s from the /sim/step arrivals."""
    node.steps.clear()
    node.crowd_size = None
    procs = [start(policy_cmd, work / f'policy_{name}.log')]
    sim = start([shutil.which('sim_node') or 'sim_node', '--ros-args', *scenario,
                 '-p', 'timing:=lockstep', '-p', 'cmd_stamped:=true',
                 '-p', f'episodes:={episodes}', '-p', 'wait_step_subscribers:=1'],
                work / f'sim_{name}.log')
    procs.append(sim)
    try:
        if steps is None:
            spin_until(node, lambda: sim.poll() is not None, 600.0, f'the {name} episodes')
            if sim.returncode != 0:
                raise SystemExit(f'bench_latency: sim_node failed, see {work / f"sim_{name}.log"}')
        else:
            spin_until(node, lambda: len(node.steps) > steps or sim.poll() is not None, 600.0,
                       f'{steps} {name} steps')
    finally:
        for proc in procs:
            stop(proc)
    span = node.steps[-1] - node.steps[0]
    return {'steps': len(node.steps), 'seconds': span, 'steps_per_s': (len(node.steps) - 1) / span}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--model', type=Path, default=DEFAULT_MODEL,
                        help='policy model (.zip + sidecar); default: the shipped default policy')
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
    parser.add_argument('--crowd-env', default='2', help='large-crowd scenario env')
    parser.add_argument('--crowd-path', default='SI')
    parser.add_argument('--crowd-density', type=float, default=1.5)
    parser.add_argument('--crowd-steps', type=int, default=60,
                        help='large-crowd lockstep steps (0: skip)')
    parser.add_argument('--compute-samples', type=int, default=100,
                        help='decision compute samples (each waits one control period)')
    parser.add_argument('--peer', choices=PEERS, help=argparse.SUPPRESS)  # a peer process
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'bench_latency.json')
    args = parser.parse_args()
    if args.peer:
        run_peer(args.peer)
        return 0
    work = Path(tempfile.mkdtemp(prefix='bench_latency_'))
    model = args.model.resolve()
    scenario, density = scenario_for(parse_env(args.env), args.path_type, args.density, 0.1,
                                     args.seed)
    session = SimSession(scenario, SimConfig(dt=0.1, density=density), RewardConfig(),
                         SemanticSensors(scenario, SensorsConfig.load()),
                         pedestrian_range=args.pedestrian_range or None)
    snaps = [session.reset(args.seed)]
    for _ in range(49):
        snaps.append(session.step(np.array([0.5, 0.0, 0.1])))
    scenario_args = ['-p', f'env:={args.env}', '-p', f'path_type:={args.path_type}',
                     '-p', f'density:={args.density}', '-p', f'seed:={args.seed}',
                     '-p', f'pedestrian_range:={args.pedestrian_range}']
    crowd_args = ['-p', f'env:={args.crowd_env}', '-p', f'path_type:={args.crowd_path}',
                  '-p', f'density:={args.crowd_density}', '-p', f'seed:={args.seed}']
    policy_cmd = [shutil.which('policy_node') or 'policy_node', '--ros-args',
                  '-p', f'model:={model}', '-p', 'cmd_stamped:=true', '-p', 'mode:=event']
    lockstep_policy = [*policy_cmd, '-p', 'reliable_inputs:=true']
    rclpy.init()
    node = Bench()
    procs = [start([sys.executable, __file__, '--peer', peer], work / f'{peer}.log')
             for peer in PEERS]
    crowd = compute = None
    try:
        procs.append(start(policy_cmd, work / 'policy.log'))
        spin_until(node, node.connected, 120.0, 'the policy node and the peers')
        node.pubs[topics.GOAL_POSE].publish(convert.goal_to_msg(snaps[0].goal))
        times, lost = measure_latency(node, snaps, args.rate, args.samples, args.warmup)
        load = os.getloadavg()
        stop(procs.pop())
        node.drop_sensor_publishers()
        throughput = lockstep_run(node, lockstep_policy, scenario_args, work, 'lockstep',
                                  args.episodes, None)
        if args.crowd_steps:
            crowd = {**lockstep_run(node, lockstep_policy, crowd_args, work, 'crowd', 0,
                                    args.crowd_steps), 'pedestrians': node.crowd_size}
        compute = decision_compute(model, snaps, 1.0 / args.rate, args.compute_samples)
    finally:
        for proc in procs:
            stop(proc)
        node.destroy_node()
        rclpy.try_shutdown()
    stats = {kind: summary_ms(values) for kind, values in times.items()}
    lat, ping, echo = stats['policy'], stats['ping'], stats['observation']
    ratio = lat['median_ms'] / ping['median_ms']
    config = {**vars(args), 'model': str(model), 'out': str(args.out),
              'image_sizes': {'fpv': list(snaps[0].fpv.labels.shape),
                              'bev': list(snaps[0].bev.labels.shape)},
              'pedestrians': len(snaps[0].pedestrians), 'cpu_count': os.cpu_count(),
              'load_average': load, 'load_average_end': os.getloadavg()}
    write_results(args.out, config, closed_loop_latency={**lat, 'unanswered': lost},
                  ping_pong=ping, observation_echo=echo, median_ratio=ratio,
                  median_ratio_observation_echo=lat['median_ms'] / echo['median_ms'],
                  target_met=bool(ratio <= 2.0), lockstep=throughput, large_crowd=crowd,
                  decision_compute_ms=compute)
    print(f'closed loop       median {lat["median_ms"]:.2f} ms  p99 {lat["p99_ms"]:.2f} ms  '
          f'({lost} observations unanswered)')
    print(f'ping-pong         median {ping["median_ms"]:.2f} ms  p99 {ping["p99_ms"]:.2f} ms')
    print(f'observation echo  median {echo["median_ms"]:.2f} ms  p99 {echo["p99_ms"]:.2f} ms')
    print(f'ratio of medians {ratio:.1f} vs ping-pong (target <= 2: '
          f'{"met" if ratio <= 2 else "NOT met"}), '
          f'{lat["median_ms"] / echo["median_ms"]:.1f} vs the observation echo')
    print(f'lockstep          {throughput["steps_per_s"]:.1f} steps/s over {throughput["steps"]} '
          'steps')
    if crowd:
        print(f'large crowd       {crowd["steps_per_s"]:.1f} steps/s over {crowd["steps"]} steps '
              f'({crowd["pedestrians"]} pedestrians)')
    for kind, parts in compute.items():
        print(f'decision compute  {kind}: policy input {parts["policy_input"]:.2f} ms, '
              f'action {parts["action"]:.2f} ms')
    print(f'load average {load[0]:.2f} on {os.cpu_count()} cores; results: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
