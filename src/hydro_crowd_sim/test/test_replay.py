"""ETH/UCY replay: parsing, resampling without extrapolation, headings, the replay scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hydro_crowd_sim.core.replay import build_replay_scenario, load_ethucy, resample
from hydro_crowd_sim.core.scenario import respawn, spawn_crowd
from hydro_crowd_sim.core.world import PedestrianSpec
from hydro_msgs_py.params import project_path

DATA = project_path('data/eth_ucy')
SHIPPED = {'biwi_hotel': (389, 18), 'crowds_zara01': (148, 20), 'uni_examples': (118, 9)}


def write(tmp_path: Path, rows: list[str], name: str = 'scene.txt') -> Path:
    path = tmp_path / name
    path.write_text('\n'.join(rows) + '\n')
    return path


def rp_of(path: Path, dt: float = 0.1):
    return resample(load_ethucy(path), dt, PedestrianSpec(), np.random.default_rng(0))


@pytest.mark.skipif(not DATA.is_dir(), reason='shared ETH/UCY data not present')
@pytest.mark.parametrize('name', sorted(SHIPPED))
def test_shipped_files(name):
    n_peds, most = SHIPPED[name]
    tracks = load_ethucy(DATA / f'{name}.txt')
    assert len(np.unique(tracks.ped)) == n_peds
    frames, counts = np.unique(tracks.frame, return_counts=True)
    assert counts.max() == most
    sc = build_replay_scenario(DATA / f'{name}.txt', dt=0.4)
    rp = sc.replay
    at_samples = [rp.count_at(f * 0.04 - frames[0] * 0.04) for f in frames]
    assert np.array_equal(at_samples, counts)  # dt = sample step: exactly the data
    lo, hi = sc.bounds[:2], sc.bounds[2:]
    assert (tracks.xy >= lo + 2.0 - 1e-9).all() and (tracks.xy <= hi - 2.0 + 1e-9).all()
    assert sc.walkable_area == pytest.approx(np.prod(hi - lo), rel=1e-6)


def test_linear_interpolation_and_velocity(tmp_path):
    path = write(tmp_path, ['0\t1\t0.0\t0.0', '10\t1\t0.4\t0.0', '20\t1\t0.4\t0.8'])
    rp = rp_of(path)
    assert rp.n_steps == 9  # 0.0 .. 0.8 s
    assert np.allclose(rp.position[:, 0], [0, .1, .2, .3, .4, .4, .4, .4, .4])
    assert np.allclose(rp.position[:, 1], [0, 0, 0, 0, 0, .2, .4, .6, .8])


def test_no_interpolation_across_gaps_and_no_extrapolation(tmp_path):
    rows = ['0\t7\t0\t0', '10\t7\t0.4\t0', '50\t7\t2.0\t0', '60\t7\t2.4\t0', '30\t8\t5\t5']
    rp = rp_of(write(tmp_path, rows))
    present = [rp.count_at(t) for t in np.arange(0, 2.45, 0.1)]
    times = np.arange(0, 2.45, 0.1)
    ped7 = [(t <= 0.4 + 1e-9) or (t >= 2.0 - 1e-9) for t in times]
    ped8 = [abs(t - 1.2) < 1e-9 for t in times]
    assert present == [int(a) + int(b) for a, b in zip(ped7, ped8, strict=True)]


def test_heading_from_motion_kept_when_standing(tmp_path):
    rows = [f'{10 * k}\t1\t{0.4 * min(k, 5)}\t{0.4 * max(0, k - 8)}' for k in range(15)]
    rp = resample(load_ethucy(write(tmp_path, rows)), 0.1, PedestrianSpec(),
                  np.random.default_rng(0), smooth_s=0.0)
    t = np.arange(rp.n_steps) * 0.1
    yaw = rp.yaw
    assert np.allclose(yaw[t < 1.9], 0.0)  # walking along +x
    standing = (t > 2.05) & (t < 3.15)
    assert np.allclose(yaw[standing], 0.0)  # standing still: last heading kept
    assert np.allclose(yaw[t > 3.3], np.pi / 2)  # walking along +y


def test_heading_is_smoothed(tmp_path):
    # zig-zag walk along +x: raw headings swing +-45 deg, the smoothed ones much less
    rows = [f'{10 * k}\t1\t{0.4 * k}\t{0.4 * (k % 2)}' for k in range(20)]
    rp = resample(load_ethucy(write(tmp_path, rows)), 0.1, PedestrianSpec(),
                  np.random.default_rng(0), smooth_s=0.8)
    assert np.abs(rp.yaw[8:-8]).max() < np.radians(20)


@pytest.mark.parametrize('bad, what', [
    ('10\t1\t0.5', 'expected 4 fields'),
    ('10\t1\tx\t0.5', 'non-numeric'),
    ('10\t1\tnan\t0.5', 'non-finite'),
])
def test_malformed_line_names_file_and_line(tmp_path, bad, what):
    path = write(tmp_path, ['0\t1\t0\t0', '', bad], name='broken.txt')
    with pytest.raises(ValueError) as info:
        load_ethucy(path)
    assert f'{path}:3' in str(info.value) and what in str(info.value)


def test_duplicate_and_empty(tmp_path):
    with pytest.raises(ValueError, match='two lines for frame'):
        load_ethucy(write(tmp_path, ['0\t1\t0\t0', '0\t1\t1\t1']))
    with pytest.raises(ValueError, match='no observations'):
        load_ethucy(write(tmp_path, ['# nothing'], name='empty.txt'))


def test_unseen_dense_file(tmp_path):
    rng = np.random.default_rng(0)
    rows = []
    for p in range(300):  # 300 pedestrians, crossing along x, ids not contiguous
        start, y = int(rng.integers(0, 40)) * 10, rng.uniform(-3, 3)
        for k in range(int(rng.integers(2, 30))):
            rows.append(f'{start + 10 * k}.0\t{1000 + 3 * p}.0\t{0.5 * k - 5:.3f}\t'
                        f'{y + rng.uniform(-0.05, 0.05):.3f}')
    sc = build_replay_scenario(write(tmp_path, rows), dt=0.1)
    crowd = spawn_crowd(sc, None, np.random.default_rng(1))
    assert crowd.n == 300 and not crowd.reactive.any()
    assert set(crowd.track_id.tolist()) == {1000 + 3 * p for p in range(300)}
    sc.replay.apply(crowd, 2.0)
    assert crowd.active.sum() == sc.replay.count_at(2.0) > 0
    assert (crowd.box[crowd.active] > 0).all()
    assert len(respawn(sc, crowd, np.random.default_rng(0), 2.0)) == 0
    # the crowd walks along x, so the agent crosses along y through the middle
    assert np.isclose(sc.agent_start[0], sc.agent_goal[0])
    assert sc.agent_goal[1] > sc.agent_start[1]


def test_replay_scenario_is_deterministic(tmp_path):
    rows = [f'{10 * k}\t{p}\t{0.3 * k}\t{p}' for p in range(4) for k in range(6)]
    path = write(tmp_path, rows)
    a, b = build_replay_scenario(path, seed=3), build_replay_scenario(path, seed=3)
    assert np.array_equal(a.replay.rest_box, b.replay.rest_box)
    assert np.array_equal(a.replay.position, b.replay.position)
    with pytest.raises(ValueError, match='dt'):
        build_replay_scenario(path, dt=-0.1)
