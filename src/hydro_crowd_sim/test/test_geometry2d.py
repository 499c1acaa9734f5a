"""The 2-D helpers against hand-worked cases and a brute-force reference."""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.geometry2d import crossing_edges, first_polygon, points_in_polygon


def _ray_crossings(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Reference: the even-odd rule with numpy, one row of edge tests per point."""
    x, y = points[:, 0:1], points[:, 1:2]
    x1, y1 = poly[:, 0], poly[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    crosses = (y1 > y) != (y2 > y)
    with np.errstate(divide='ignore', invalid='ignore'):
        xint = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    return np.count_nonzero(crosses & (x < xint), axis=1) % 2 == 1


def test_points_in_a_concave_polygon_by_hand():
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)  # an L
    pts = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 1.5], [1.5, 1.5], [3, 0.5], [-0.1, 1]])
    assert points_in_polygon(pts, ell).tolist() == [True, True, True, False, False, False]
    assert points_in_polygon(np.zeros((0, 2)), ell).shape == (0,)


def test_points_in_random_polygons_match_the_reference():
    rng = np.random.default_rng(0)
    for trial in range(100):
        poly = rng.uniform(-5, 5, (int(rng.integers(3, 9)), 2))
        if trial % 3 == 0:
            poly = np.round(poly)  # horizontal edges and repeated vertices
        pts = np.round(rng.uniform(-6, 6, (400, 2)), 1)  # points on edges and vertices too
        assert np.array_equal(points_in_polygon(pts, poly), _ray_crossings(pts, poly)), trial


def test_first_polygon_is_the_first_containing_one():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    tri = np.array([[1.0, 1.0], [4.0, 1.0], [1.0, 4.0]])
    vertices, starts = np.concatenate([square, tri]), np.array([0, 4, 7])
    pts = np.array([[0.5, 0.5], [1.5, 1.5], [3.0, 1.2], [5.0, 5.0], [-1.0, 1.0]])
    assert first_polygon(pts, vertices, starts).tolist() == [0, 0, 1, -1, -1]
    for poly in (square, tri):  # each polygon alone: points_in_polygon's test
        alone = first_polygon(pts, poly, np.array([0, len(poly)]))
        assert ((alone == 0) == points_in_polygon(pts, poly)).all()


def test_crossing_edges_finds_self_intersections_only():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    assert crossing_edges(square) is None
    assert crossing_edges(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]])) is None
    concave = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [2.0, 1.0], [0.0, 4.0]])
    assert crossing_edges(concave) is None
    bow_tie = np.array([[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]])
    assert crossing_edges(bow_tie) == (0, 2)
    # a vertex touching a non-adjacent edge, and an edge doubling back over another
    touch = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [2.0, 0.0], [0.0, 4.0]])
    assert crossing_edges(touch) == (0, 2)
    assert crossing_edges(np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [1.0, 0.0],
                                    [0.0, 1.0]])) is not None
