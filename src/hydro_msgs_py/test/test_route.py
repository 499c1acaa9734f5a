"""Progress and sub-goal along a plan (hydro_msgs_py.route)."""

import numpy as np
import pytest

from hydro_msgs_py.data import Plan, VehicleSet
from hydro_msgs_py.route import arc_lengths, locate, point_at, project, route_length

L_ROUTE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]])


def test_arc_lengths_and_total():
    assert arc_lengths(L_ROUTE).tolist() == [0.0, 10.0, 15.0]
    assert route_length(L_ROUTE) == 15.0
    assert route_length(np.array([[1.0, 2.0]])) == 0.0


def test_projection_measures_progress_along_the_route_not_straight_distance():
    # beside the corner, inside the L: straight distance to the goal is small, progress is not
    progress, offset = project(L_ROUTE, np.array([9.5, 2.0]))
    assert progress == pytest.approx(12.0)
    assert offset == pytest.approx(0.5)
    progress, offset = project(L_ROUTE, np.array([3.0, -2.0]))
    assert (progress, offset) == (pytest.approx(3.0), pytest.approx(2.0))


def test_subgoal_is_lookahead_further_and_clipped_at_the_goal():
    here = locate(L_ROUTE, np.array([8.0, 0.5]), lookahead=3.0)
    assert here.progress == pytest.approx(8.0)
    assert here.remaining == pytest.approx(7.0)
    np.testing.assert_allclose(here.subgoal, [10.0, 1.0])
    end = locate(L_ROUTE, np.array([10.0, 4.0]), lookahead=3.0)
    np.testing.assert_allclose(end.subgoal, [10.0, 5.0])
    assert end.remaining == pytest.approx(1.0)


def test_point_at_is_vectorized_and_clipped():
    np.testing.assert_allclose(point_at(L_ROUTE, np.array([-1.0, 5.0, 12.0, 99.0])),
                               [[0, 0], [5, 0], [10, 2], [10, 5]])


def test_a_one_point_route_is_the_goal():
    here = locate(np.array([[2.0, 2.0]]), np.array([5.0, 6.0]), lookahead=3.0)
    assert (here.progress, here.remaining, here.offset) == (0.0, 0.0, 5.0)
    np.testing.assert_allclose(here.subgoal, [2.0, 2.0])


@pytest.mark.parametrize('route', [np.zeros((0, 2)), np.zeros((3, 3)),
                                   np.array([[0.0, 0.0], [np.nan, 1.0]])])
def test_bad_routes_fail_naming_the_route(route):
    with pytest.raises(ValueError, match='route'):
        locate(route, np.zeros(2), 1.0)


@pytest.mark.parametrize('lookahead', [-1.0, np.nan, np.inf])
def test_bad_lookahead_fails(lookahead):
    with pytest.raises(ValueError, match='lookahead'):
        locate(L_ROUTE, np.zeros(2), lookahead)


def test_plan_and_vehicle_values_validate():
    assert len(Plan(0, L_ROUTE)) == 3
    with pytest.raises(ValueError, match='at least one pose'):
        Plan(0, np.zeros((0, 2)))
    with pytest.raises(ValueError, match='non-finite'):
        Plan(0, np.array([[0.0, np.nan]]))
    cars = VehicleSet(0, np.array([3]), np.array([[1.0, 2.0]]), np.array([0.5]),
                      np.array([[4.5, 1.8, 1.5]]))
    assert len(cars) == 1
