"""Observation builder i^t = FE(g) + FE(m) + p (Eq. 1): layout, batching, object rows, bad
input."""

import math
import subprocess
import sys

import numpy as np
import pytest
import torch as th

from hydro_msgs_py.classes import CLASS_ID, NUM_CLASSES
from hydro_nav_policy.feature_extractor import EncoderSpec, SemanticEncoder
from hydro_nav_policy.observation import (
    OBJECT_FIELDS,
    OBJECT_SIZE,
    PROGRESS_SIZE,
    STATE_FIELDS,
    STATE_SIZE,
    ObservationLayout,
    SensorEncoders,
    agent_state_vector,
    bev_scan,
    build_observation,
    object_vectors,
    world_to_body,
)

R = 16


@pytest.fixture(scope='module')
def encoders():
    th.manual_seed(0)
    fpv = SemanticEncoder(EncoderSpec(sensor='fpv', height=32, width=48, features=R,
                                      channels=(8, 8)))
    bev = SemanticEncoder(EncoderSpec(sensor='bev', height=32, width=32, features=R,
                                      channels=(8, 8)))
    with th.no_grad():  # non-trivial batch-norm statistics
        fpv(th.randint(0, NUM_CLASSES, (16, 32, 48), dtype=th.uint8))
        bev(th.randint(0, NUM_CLASSES, (16, 32, 32), dtype=th.uint8))
    return SensorEncoders(fpv, bev)  # sets both to eval


def inputs(b, seed=0):
    rng = np.random.default_rng(seed)
    return dict(
        fpv=rng.integers(0, NUM_CLASSES, (b, 32, 48), dtype=np.uint8),
        bev=rng.integers(0, NUM_CLASSES, (b, 32, 32), dtype=np.uint8),
        position=rng.normal(size=(b, 2)),
        yaw=rng.uniform(-math.pi, math.pi, b),
        velocity_body=rng.normal(size=(b, 2)),
        yaw_rate=rng.normal(size=b),
        subgoal=rng.normal(size=(b, 2)) * 5,
        remaining=rng.uniform(0.0, 30.0, b),
        objects=rng.normal(size=(b, OBJECT_SIZE * 3)),
    )


def test_layout_and_batching(encoders):
    layout = encoders.layout(2, 1)
    assert layout.size == 2 * R + STATE_SIZE + 3 * OBJECT_SIZE and STATE_SIZE == len(
        STATE_FIELDS) == 8 and OBJECT_SIZE == len(OBJECT_FIELDS) == 7
    assert not encoders.fpv.training and not encoders.bev.training
    x = inputs(8)
    obs = build_observation(encoders, **x)
    assert obs.shape == (8, layout.size) and obs.dtype == np.float32
    # batch rows are independent: each equals the batch-1 call
    for k in (0, 5):
        one = build_observation(encoders, **{n: v[k : k + 1] for n, v in x.items()})
        np.testing.assert_allclose(one[0], obs[k], atol=1e-6)
    sl = layout.slices()
    with th.no_grad():
        feats = encoders.fpv(th.from_numpy(x['fpv'])).numpy()
    np.testing.assert_allclose(obs[:, sl['fpv']], feats, atol=1e-6)
    np.testing.assert_allclose(obs[:, sl['state']], agent_state_vector(
        x['position'], x['yaw'], x['velocity_body'], x['yaw_rate'], x['subgoal'],
        x['remaining']))
    np.testing.assert_allclose(obs[:, sl['pedestrians']], x['objects'][:, :2 * OBJECT_SIZE],
                               rtol=1e-6)
    np.testing.assert_allclose(obs[:, sl['vehicles']], x['objects'][:, 2 * OBJECT_SIZE:],
                               rtol=1e-6)
    assert ObservationLayout(R, R, 0, 0).size == 2 * R + STATE_SIZE


def test_bev_scan_reads_the_distance_to_what_blocks_each_ray():
    # 32 x 32 px sidewalk, reach 16 px; a building row 8 px ahead of the centre (rows <= 7),
    # road from 4 px to the right (columns >= 20); a pedestrian painted 3 px behind: free
    bev = np.full((1, 32, 32), CLASS_ID['sidewalk'], np.uint8)
    bev[0, :8] = CLASS_ID['building']
    bev[0, :, 20:] = CLASS_ID['road']
    bev[0, 18:20, 15:17] = CLASS_ID['pedestrian']
    scan = bev_scan(bev, 4)  # forward, left, back, right
    assert scan.shape == (1, 4) and scan.dtype == np.float32
    # samples every half pixel: the first one on row 7 lies beyond 8 px ahead (8.5), the
    # first on column 20 at 4 px to the right (its edge)
    np.testing.assert_allclose(scan[0], [8.5 / 16, 1.0, 1.0, 4.0 / 16])
    assert bev_scan(bev, 0).shape == (1, 0)
    bev[0, 24:] = CLASS_ID['crosswalk_closed']  # a red crossing from 8 px behind blocks that ray
    assert bev_scan(bev, 4)[0, 2] == pytest.approx(8.0 / 16)
    everything_blocked = np.full((2, 32, 32), CLASS_ID['obstacle'], np.uint8)
    np.testing.assert_allclose(bev_scan(everything_blocked, 8), 0.5 / 16)


def test_the_scan_is_the_last_part_of_the_observation(encoders):
    x = inputs(3)
    layout = encoders.layout(2, 1, 8)
    obs = build_observation(encoders, **x, scan_rays=8)
    assert obs.shape == (3, layout.size) and layout.size == encoders.layout(2, 1).size + 8
    sl = layout.slices()
    np.testing.assert_allclose(obs[:, sl['scan']], bev_scan(x['bev'], 8))
    np.testing.assert_allclose(obs[:, :sl['scan'].start], build_observation(encoders, **x))


def test_the_progress_part_comes_after_the_scan_where_a_window_is_set(encoders):
    x = inputs(3)
    layout = encoders.layout(2, 1, 8, progress_window=5.0)
    assert layout.size == encoders.layout(2, 1, 8).size + PROGRESS_SIZE
    assert encoders.layout(2, 1, 8, progress_window=0.0) == encoders.layout(2, 1, 8)
    progress = np.array([[0.5, 1.0], [0.0, 0.2], [-1.0, 0.0]])
    obs = build_observation(encoders, **x, scan_rays=8, progress=progress)
    sl = layout.slices()
    assert obs.shape == (3, layout.size) and sl['progress'] == slice(layout.size - 2, layout.size)
    np.testing.assert_allclose(obs[:, sl['progress']], progress)
    np.testing.assert_allclose(obs[:, :sl['progress'].start],
                               build_observation(encoders, **x, scan_rays=8))
    for bad in (np.zeros((3, 3)), np.zeros(2), np.full((3, 2), np.nan)):
        with pytest.raises(ValueError, match=r'progress: expected finite values of shape'):
            build_observation(encoders, **x, progress=bad)


def test_an_encoder_of_the_older_class_table_reads_a_closed_crosswalk_as_a_crosswalk():
    th.manual_seed(1)
    older = SensorEncoders(*(SemanticEncoder(EncoderSpec(
        sensor=s, height=32, width=w, features=R, channels=(8, 8),
        num_classes=CLASS_ID['crosswalk_closed'])) for s, w in (('fpv', 48), ('bev', 32))))
    x = inputs(2)
    x['fpv'][:, :5] = x['bev'][:, :5] = CLASS_ID['crosswalk_closed']
    as_open = {**x, 'fpv': np.where(x['fpv'] == CLASS_ID['crosswalk_closed'],
                                    CLASS_ID['crosswalk'], x['fpv']).astype(np.uint8)}
    np.testing.assert_allclose(build_observation(older.frozen(), **x),
                               build_observation(older.frozen(), **as_open), atol=1e-6)


def test_state_vector_subgoal_in_the_body_frame():
    # agent at (1, 1) facing +y: a sub-goal at (1, 3) is 2 m straight ahead, (-1, 1) 2 m left
    p = agent_state_vector(np.array([[1.0, 1.0], [1.0, 1.0]]), np.array([math.pi / 2] * 2),
                           np.array([[0.5, -0.1]] * 2), np.array([0.3, 0.3]),
                           np.array([[1.0, 3.0], [-1.0, 1.0]]), np.array([7.0, 2.0]))
    np.testing.assert_allclose(p[0], [2, 0, 7, 0.5, -0.1, 0.3, 0, 1], atol=1e-6)
    np.testing.assert_allclose(p[1, :3], [0, 2, 2], atol=1e-6)
    np.testing.assert_allclose(world_to_body(np.array([[1.0, 0.0]]), np.array([math.pi / 2])),
                               [[0.0, -1.0]], atol=1e-12)


def test_bad_images_name_the_expected_shape_and_dtype(encoders):
    x = inputs(2)
    with pytest.raises(ValueError, match=r'fpv image: expected shape \(B, 32, 48\) uint8'):
        build_observation(encoders, **{**x, 'fpv': x['fpv'][:, :, :40]})
    with pytest.raises(ValueError, match=r'bev image: expected shape \(B, 32, 32\)'):
        build_observation(encoders, **{**x, 'bev': x['bev'][0]})
    with pytest.raises(ValueError, match=r'expected dtype \(B, 32, 48\) uint8 .* got int64'):
        build_observation(encoders, **{**x, 'fpv': x['fpv'].astype(np.int64)})
    bad = x['bev'].copy()
    bad[0, 0, 0] = 200
    with pytest.raises(ValueError, match=r'unknown class id\(s\) \[200\]'):
        build_observation(encoders, **{**x, 'bev': bad})
    with pytest.raises(TypeError, match='expected a numpy array'):
        build_observation(encoders, **{**x, 'fpv': x['fpv'].tolist()})
    with pytest.raises(ValueError, match='batch sizes differ'):
        build_observation(encoders, **{**x, 'bev': x['bev'][:1]})


def test_bad_state_is_rejected(encoders):
    x = inputs(2)
    with pytest.raises(ValueError, match=r'position: expected shape \(B, 2\)'):
        build_observation(encoders, **{**x, 'position': np.zeros(2)})
    with pytest.raises(ValueError, match=r'yaw: expected shape \(2,\)'):
        build_observation(encoders, **{**x, 'yaw': np.zeros(3)})
    with pytest.raises(ValueError, match='subgoal: non-finite'):
        build_observation(encoders, **{**x, 'subgoal': np.full((2, 2), np.nan)})
    with pytest.raises(ValueError, match='remaining: must be >= 0'):
        build_observation(encoders, **{**x, 'remaining': np.array([1.0, -1.0])})
    with pytest.raises(ValueError, match=r'objects: expected shape \(B=2, 7 n\)'):
        build_observation(encoders, **{**x, 'objects': np.zeros((2, 5))})
    with pytest.raises(ValueError, match='objects: non-finite'):
        build_observation(encoders, **{**x, 'objects': np.full((2, 7), np.nan)})
    with pytest.raises(ValueError, match='batch sizes differ: images 2, state 1'):
        build_observation(encoders, **{**x, **{k: x[k][:1] for k in
                                                ('position', 'yaw', 'velocity_body',
                                                 'yaw_rate', 'subgoal', 'remaining')}})


def test_object_rows_by_hand():
    """Agent at (1, 1) facing +y moving ahead at 1 m/s: the nearest first, in the body
    frame, velocity relative to the agent, zero-padded; the one out of range is left out."""
    objects = np.array([[1.0, 5.0], [0.0, 1.0], [30.0, 1.0]])  # 4 m ahead, 1 m left, far
    vel = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    boxes = np.array([[0.3, 0.5, 1.7], [4.0, 2.0, 1.5], [1.0, 1.0, 1.0]])
    rows = object_vectors(np.array([1.0, 1.0]), math.pi / 2, np.array([1.0, 0.0]), objects,
                          vel, boxes, 3, 10.0).reshape(3, OBJECT_SIZE)
    # (0, 1) is 1 m to the agent's left (+y body), moving +x world = -y body (to its right)
    np.testing.assert_allclose(rows[0], [0, 1, -1, -1, 4, 2, 1], atol=1e-6)
    np.testing.assert_allclose(rows[1], [4, 0, 0, 0, 0.3, 0.5, 1], atol=1e-6)
    np.testing.assert_array_equal(rows[2], np.zeros(OBJECT_SIZE))
    assert object_vectors(np.zeros(2), 0.0, np.zeros(2), objects, vel, boxes, 0, 10.0).size == 0
    none = object_vectors(np.zeros(2), 0.0, np.zeros(2), np.zeros((0, 2)), np.zeros((0, 2)),
                          np.zeros((0, 3)), 2, 10.0)
    np.testing.assert_array_equal(none, np.zeros(2 * OBJECT_SIZE))
    with pytest.raises(ValueError, match='object positions: non-finite'):
        object_vectors(np.zeros(2), 0.0, np.zeros(2), np.full((1, 2), np.nan), np.zeros((1, 2)),
                       boxes[:1], 2, 10.0)


def test_each_encoder_has_its_own_r_in_the_layout():
    a = SemanticEncoder(EncoderSpec(sensor='fpv', features=8, channels=(4,), height=8, width=8))
    b = SemanticEncoder(EncoderSpec(sensor='bev', features=16, channels=(4,), height=8, width=8,
                                    code='spatial'))
    layout = SensorEncoders(a, b).layout(1, 0)
    sl = layout.slices()
    assert (sl['fpv'], sl['bev'], sl['state']) == (slice(0, 8), slice(8, 24), slice(24, 32))
    assert layout.size == 8 + 16 + STATE_SIZE + OBJECT_SIZE
    x = {k: v for k, v in inputs(1).items() if k not in ('fpv', 'bev', 'objects')}
    obs = build_observation(SensorEncoders(a, b), np.zeros((1, 8, 8), np.uint8),
                            np.zeros((1, 8, 8), np.uint8), **x,
                            objects=np.zeros((1, OBJECT_SIZE)))
    assert obs.shape == (1, layout.size)
    with th.no_grad():
        np.testing.assert_allclose(obs[:, sl['bev']], b(th.zeros(1, 8, 8, dtype=th.uint8)),
                                   atol=1e-6)


def test_observation_module_does_not_import_the_simulator():
    code = ('import sys, hydro_nav_policy.observation; '
            'bad = [m for m in sys.modules if m.startswith("hydro_crowd_sim")]; '
            'assert not bad, bad')
    subprocess.run([sys.executable, '-c', code], check=True)
