"""Episodes rebuilt from a bag give the metrics of the arrays that were recorded."""

from __future__ import annotations

import numpy as np
import pytest
from bag_fixtures import write_run

from hydro_msgs_py.data import Outcome
from hydro_msgs_py.params import project_path
from hydro_nav_policy.bag_episodes import episodes_from_bag
from hydro_nav_policy.metrics import EpisodeTrace, episode_metrics


def test_complete_episodes_match_the_recorded_arrays(tmp_path):
    truth = write_run(tmp_path / 'bag', [(5, Outcome.SUCCESS), (3, Outcome.COLLISION_PEDESTRIAN),
                                         (4, Outcome.RUNNING), (6, Outcome.TIMEOUT)],
                      drop_odom={(3, 2)})
    found = episodes_from_bag(tmp_path / 'bag', agent_half_width=0.25)
    assert found.episode_ids == [0, 1]
    assert 'did not end' in found.skipped[2]
    assert 'no /odom message' in found.skipped[3] and '(step 2)' in found.skipped[3]
    for trace, e in zip(found.traces, found.episode_ids):
        t = truth[e]
        direct = EpisodeTrace(dt=trace.dt, duration=trace.duration, agent_xy=t['xy'],
                              agent_half_width=0.25,
                              rewards=t['rewards'], outcome=trace.outcome,
                              ped_xy=[t['ped']] * len(t['xy']),
                              ped_half_width=[np.full(2, 0.25)] * len(t['xy']))
        assert trace.dt == pytest.approx(0.1)
        assert trace.duration == pytest.approx(0.1 * (len(t['xy']) - 1))  # from the stamps
        assert episode_metrics(trace) == episode_metrics(direct)
    assert [t.outcome for t in found.traces] == [Outcome.SUCCESS, Outcome.COLLISION_PEDESTRIAN]


def test_gaps_in_the_step_sequence_are_reported(tmp_path):
    from hydro_msgs_py import topics
    from hydro_msgs_py.bag import BagWriter, read_raw

    write_run(tmp_path / 'full', [(4, Outcome.SUCCESS)])
    with BagWriter(tmp_path / 'gappy') as bag:
        for name, mtype in [(topics.SIM_STEP, 'std_msgs/msg/Float64MultiArray'),
                            (topics.ODOM, 'nav_msgs/msg/Odometry'),
                            (topics.BOXES, 'visualization_msgs/msg/MarkerArray')]:
            bag.add_topic(name, mtype)
        for i, m in enumerate(read_raw(tmp_path / 'full', [topics.SIM_STEP, topics.ODOM,
                                                            topics.BOXES])):
            if not (m.topic == topics.SIM_STEP and i > 3 and i < 8):
                bag.write(m.topic, m.log_time_ns, m.data)
    found = episodes_from_bag(tmp_path / 'gappy', 0.25)
    assert not found.traces and 'gaps' in found.skipped[0]


def test_evaluate_bag_script_writes_results_and_plot(tmp_path):
    import json
    import subprocess
    import sys

    write_run(tmp_path / 'bag', [(5, Outcome.SUCCESS), (3, Outcome.COLLISION_OTHER)])
    script = project_path('scripts/evaluate_bag.py')
    out = tmp_path / 'eval.json'
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / 'bag'), '--out', str(out)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert 'SR 0.50' in proc.stdout
    result = json.loads(out.read_text())
    assert result['aggregate']['SR'] == 0.5 and result['aggregate']['episodes'] == 2
    assert result['git_revision'] and 'evaluate_bag.py' in result['command']
    assert [row['outcome'] for row in result['episodes']] == ['success', 'collision_other']
    assert out.with_suffix('.png').stat().st_size > 1000


KILLED_RUN = '''
import os, signal, sys
from pathlib import Path
sys.path.insert(0, sys.argv[2])
from hydro_msgs_py.bag import BagWriter
from hydro_msgs_py.data import Outcome
from bag_fixtures import write_run
BagWriter.close = lambda self: os.kill(os.getpid(), signal.SIGKILL)  # dies before it closes
write_run(Path(sys.argv[1]), [(40, Outcome.SUCCESS), (40, Outcome.COLLISION_OTHER)] * 6)
'''


def run_script(name: str, *args: str):
    import subprocess
    import sys
    script = project_path('scripts') / name
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True,
                          check=False)


def test_evaluate_bag_reads_a_killed_recorders_bag_and_states_the_loss(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path
    bag = tmp_path / 'bag'
    proc = subprocess.run([sys.executable, '-c', KILLED_RUN, str(bag),
                           str(Path(__file__).resolve().parent)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == -9 and not (bag / 'metadata.yaml').exists(), proc.stderr
    out = tmp_path / 'eval.json'
    done = run_script('evaluate_bag.py', str(bag), '--out', str(out))
    assert done.returncode == 0, done.stderr
    assert 'recovered: ' in done.stdout and 'the MCAP has no footer' in done.stdout
    result = json.loads(out.read_text())
    episodes = result['aggregate']['episodes']
    assert 0 < episodes < 12  # the episodes of the complete chunks; the last chunk is lost
    assert [row['episode'] for row in result['episodes']] == list(range(episodes))
    assert 'lost: ' in result['recovered']


@pytest.mark.parametrize(('script', 'content', 'reason'), [
    ('inspect_bag.py', b'', 'empty file (0 bytes)'),
    ('inspect_bag.py', b'not a bag at all' * 64, 'not an MCAP file'),
    ('inspect_bag.py', b'\x89MCAP0\r\n\x01\x10\x00\x00', 'no message to recover'),
    ('evaluate_bag.py', b'', 'empty file (0 bytes)'),
])
def test_unreadable_bags_are_one_line_and_exit_1(tmp_path, script, content, reason):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'bag.mcap').write_bytes(content)
    done = run_script(script, str(tmp_path / 'bag'))
    assert done.returncode == 1
    assert reason in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
