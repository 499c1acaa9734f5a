"""Collision geometry against hand-worked cases, the broad phase and the swept test."""

import math

import numpy as np
import pytest

from hydro_crowd_sim.core.collision import (
    candidate_pairs,
    contact_keys,
    count_new_contacts,
    crowd_contacts,
    first_contact,
    obb_gap,
    obb_overlap,
    sat_separation,
    segments_as_boxes,
    swept_hit,
)


def box(cx, cy, yaw, hx, hy):
    return np.array([cx, cy, yaw, hx, hy], dtype=np.float64)


def test_axis_aligned_gap_and_normal():
    g, nx, ny = obb_gap(box(0, 0, 0, 1.0, 0.5), box(3, 0, 0, 0.5, 0.5))
    assert g == pytest.approx(1.5)
    assert (nx, ny) == pytest.approx((-1.0, 0.0))  # from the second body to the first


def test_overlap_gives_minus_penetration_depth():
    a, b = box(0, 0, 0, 1.0, 0.5), box(1.2, 0.1, 0, 0.5, 0.5)
    g, nx, ny = obb_gap(a, b)
    assert g == pytest.approx(-0.3)  # x overlap 0.3 < y overlap 0.9
    assert (nx, ny) == pytest.approx((-1.0, 0.0))
    assert obb_overlap(a, b)


def test_rotated_corner_to_face():
    # a unit square turned 45 deg: its corner reaches x = 2 - 0.5 sqrt(2)
    g, nx, ny = obb_gap(box(0, 0, 0, 1.0, 1.0), box(2, 0, math.pi / 4, 0.5, 0.5))
    assert g == pytest.approx(1.0 - 0.5 * math.sqrt(2))
    assert (nx, ny) == pytest.approx((-1.0, 0.0))


def test_corner_to_corner_is_euclidean_not_sat():
    a, b = box(0, 0, 0, 0.5, 0.5), box(2, 2, 0, 0.5, 0.5)
    g, nx, ny = obb_gap(a, b)
    assert g == pytest.approx(math.sqrt(2))  # corners (0.5, 0.5) and (1.5, 1.5)
    assert (nx, ny) == pytest.approx((-1 / math.sqrt(2), -1 / math.sqrt(2)))
    assert sat_separation(a, b)[0] == pytest.approx(1.0)  # SAT alone: a lower bound


def test_sat_separates_on_a_rotated_axis_where_aabbs_overlap():
    bar = box(0, 0, math.pi / 4, 1.0, 0.05)  # thin bar along (1, 1)
    sq = box(0.6, -0.6, 0.0, 0.2, 0.2)  # inside the bar's bounding box
    assert not obb_overlap(bar, sq)
    g, _, _ = obb_gap(bar, sq)
    assert g == pytest.approx(0.6 * math.sqrt(2) - 0.4 / math.sqrt(2) - 0.05)
    assert obb_overlap(bar, box(0.2, -0.2, 0.0, 0.2, 0.2))


def test_segment_as_zero_width_box():
    wall = segments_as_boxes(np.array([[[-5.0, 1.0], [5.0, 1.0]]]))[0]
    assert wall == pytest.approx([0.0, 1.0, 0.0, 5.0, 0.0])
    g, nx, ny = obb_gap(box(0, 0, 0, 0.3, 0.25), wall)
    assert g == pytest.approx(0.75)
    assert (nx, ny) == pytest.approx((0.0, -1.0))
    assert obb_overlap(box(0, 0.9, 0, 0.3, 0.25), wall)


def test_broad_phase_matches_brute_force():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 30, (400, 2))
    pos[::7] += 500.0  # far outliers: the grid grows its cells instead of exploding
    active = rng.random(400) < 0.9
    pairs = candidate_pairs(pos, active, 2.0)
    got = {tuple(p) for p in pairs}
    assert len(got) == len(pairs)
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    i, j = np.nonzero((d < 2.0) & active[:, None] & active[None])
    want = {(a, b) for a, b in zip(i, j) if a < b}
    assert got == want


def test_broad_phase_grows_its_output_for_a_dense_cluster():
    # 300 points within 1 m: every pair is a candidate, far more than the initial 8 per point
    pos = np.random.default_rng(4).uniform(0, 1, (300, 2))
    pairs = candidate_pairs(pos, np.ones(300, dtype=bool), 2.0)
    assert len(pairs) == 300 * 299 // 2
    assert {tuple(p) for p in pairs} == {(a, b) for a in range(300) for b in range(a + 1, 300)}


def test_crowd_contacts_match_pairwise_sat_when_static():
    rng = np.random.default_rng(5)
    n = 120
    boxes = np.column_stack([rng.uniform(0, 8, (n, 2)), rng.uniform(-3, 3, n),
                             np.full(n, 0.15), np.full(n, 0.25)])  # fmt: skip
    active = np.ones(n, dtype=bool)
    got = {tuple(p) for p in crowd_contacts(boxes, boxes, active, 0.0)}
    want = {(i, j) for i in range(n) for j in range(i + 1, n) if obb_overlap(boxes[i], boxes[j])}
    assert got == want and len(want) > 0


def test_no_tunnelling_through_a_thin_wall_at_top_speed():
    # 2 m/s over a 1 s step: start and end poses are both clear of the wall
    wall = segments_as_boxes(np.array([[[0.0, -5.0], [0.0, 5.0]]]))
    a0, a1 = box(-1.0, 0, 0, 0.15, 0.25), box(1.0, 0, 0, 0.15, 0.25)
    assert not obb_overlap(a0, wall[0]) and not obb_overlap(a1, wall[0])
    t = swept_hit(a0, a1, wall[0], wall[0])
    assert 0.0 < t < 1.0
    k, t2 = first_contact(a0, a1, wall, wall, np.ones(1, dtype=bool))
    assert k == 0 and t2 == t


def test_no_tunnelling_between_fast_pedestrians():
    # head-on at a closing speed of 8 m/s over 0.1 s: they swap sides within one step
    p0 = np.array([box(-0.4, 0, 0, 0.12, 0.22), box(0.4, 0, math.pi, 0.12, 0.22)])
    p1 = np.array([box(0.4, 0, 0, 0.12, 0.22), box(-0.4, 0, math.pi, 0.12, 0.22)])
    assert not obb_overlap(p1[0], p1[1])
    pairs = crowd_contacts(p0, p1, np.ones(2, dtype=bool), 0.8)
    assert pairs.tolist() == [[0, 1]]


def _every_sample_hit(a0, a1, b0, b1):
    """Reference for ``swept_hit``: the same sub-step grid, every sample tested."""
    r = max(math.hypot(*a0[3:]), math.hypot(*a1[3:]))
    r += max(math.hypot(*b0[3:]), math.hypot(*b1[3:]))
    d0, m = a0[:2] - b0[:2], (a1[:2] - a0[:2]) - (b1[:2] - b0[:2])
    mm = float(m @ m)
    t_close = 0.0 if mm < 1e-12 else min(1.0, max(0.0, -float(d0 @ m) / mm))
    if float(np.sum((d0 + t_close * m) ** 2)) >= r * r:
        return -1.0
    da = (a1[2] - a0[2] + math.pi) % (2 * math.pi) - math.pi
    db = (b1[2] - b0[2] + math.pi) % (2 * math.pi) - math.pi
    rel = math.sqrt(mm) + abs(da) * math.hypot(*a1[3:]) + abs(db) * math.hypot(*b1[3:])
    ext = [v for v in (*a0[3:], *a1[3:], *b0[3:], *b1[3:]) if v > 1e-6]
    n_sub = max(1, math.ceil(rel / (0.5 * (min(ext) if ext else 1e-3))))
    for k in range(1, n_sub + 1):
        t = k / n_sub
        a, b = a0 + t * (a1 - a0), b0 + t * (b1 - b0)
        a[2], b[2] = a0[2] + t * da, b0[2] + t * db  # yaw on the short arc
        if sat_separation(a, b)[0] < 0.0:
            return t
    return -1.0


def test_skipping_samples_the_gap_covers_gives_the_every_sample_result():
    # close, turning, growing bodies (and walls) in crowd-like moves: the first hit sample
    # must be exactly the one testing every sample would find
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(3000):
        a0 = box(0.0, 0.0, rng.uniform(-3, 3), rng.uniform(0.0, 0.4), rng.uniform(0.0, 0.4))
        b0 = box(*rng.normal(0.0, 0.6, 2), rng.uniform(-3, 3), *rng.uniform(0.0, 0.4, 2))
        if rng.random() < 0.2:
            b0[4] = 0.0
        a1, b1 = (p + np.r_[rng.normal(0.0, 0.3, 2), rng.normal(0.0, 1.0, 1),
                            rng.normal(0.0, 0.03, 2)] for p in (a0, b0))  # fmt: skip
        a1[3:], b1[3:] = np.abs(a1[3:]), np.abs(b1[3:])
        t = swept_hit(a0, a1, b0, b1)
        assert t == _every_sample_hit(a0, a1, b0, b1)
        hits += t >= 0.0
    assert 300 < hits < 2700  # both outcomes are well represented


def test_first_contact_picks_the_earliest_and_skips_inactive():
    a0, a1 = box(0, 0, 0, 0.15, 0.25), box(4.0, 0, 0, 0.15, 0.25)
    others = np.array([box(3.0, 0, 0, 0.2, 0.2), box(1.5, 0, 0, 0.2, 0.2),
                       box(0.9, 5, 0, 0.2, 0.2)])  # fmt: skip
    k, t = first_contact(a0, a1, others, others, np.ones(3, dtype=bool))
    assert k == 1 and 0.25 < t < 0.4
    k, _ = first_contact(a0, a1, others, others, np.array([True, False, True]))
    assert k == 0
    assert first_contact(a0, a1, others[2:], others[2:], np.ones(1, dtype=bool))[0] == -1


def test_new_contacts_count_onsets_only():
    n = 10
    k1 = contact_keys(np.array([[1, 2], [3, 4]]), n)
    k2 = contact_keys(np.array([[3, 4], [5, 6], [1, 7]]), n)
    assert count_new_contacts(np.zeros(0, dtype=np.int64), k1) == 2
    assert count_new_contacts(k1, k2) == 2  # (3, 4) lasts, (5, 6) and (1, 7) are new
