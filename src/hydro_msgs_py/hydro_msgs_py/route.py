"""Geometry of a global plan (``/plan``, nav_msgs/Path): progress along it and its sub-goal.

One implementation for every user of the route: the simulator's reward and outcome
bookkeeping, the Gymnasium env's observation, the policy node (whose plan comes from
``/plan``; on a robot from Nav2's planner server), the baselines, the local planner and the
metrics. Pure numpy, no ROS import.

A plan is a polyline ``route`` (K, 2), K >= 1, from start to goal. Progress is the arc length
of the position's projection onto the polyline (its closest point); the sub-goal is the point
``lookahead`` metres further along the polyline (the goal when that is past its end), as a
learned local planner in the field (DRL-VO, Arena-Rosnav) is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RoutePoint:
    """Where a position stands on a route."""

    progress: float  # arc length of the projection from the route's start, m
    remaining: float  # arc length from the projection to the route's end, m
    subgoal: np.ndarray  # (2,) the point ``lookahead`` m further along the route
    offset: float  # distance from the position to its projection, m


def _check_route(route: np.ndarray) -> np.ndarray:
    route = np.asarray(route, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 1:
        raise ValueError(f'route: expected shape (K >= 1, 2), got {route.shape}')
    if not np.isfinite(route).all():
        raise ValueError('route: non-finite values (NaN or inf)')
    return route


def arc_lengths(route: np.ndarray) -> np.ndarray:
    """(K,) cumulative arc length of each vertex of ``route`` (K, 2), starting at 0."""
    route = _check_route(route)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(route, axis=0), axis=1))])


def route_length(route: np.ndarray) -> float:
    """Total arc length of ``route`` (K, 2), m."""
    return float(arc_lengths(route)[-1])


def point_at(route: np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """The point(s) at arc length ``s`` along ``route`` (clipped to [0, length])."""
    route = _check_route(route)
    arc = arc_lengths(route)
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, arc[-1])
    if len(route) == 1:
        return np.broadcast_to(route[0], (*s.shape, 2)).copy()
    j = np.clip(np.searchsorted(arc, s, side='right') - 1, 0, len(route) - 2)
    seg = route[j + 1] - route[j]
    length = np.maximum(arc[j + 1] - arc[j], 1e-12)
    return route[j] + ((s - arc[j]) / length)[..., None] * seg


def project(route: np.ndarray, position: np.ndarray) -> tuple[float, float]:
    """(progress, offset): arc length of the closest point of ``route`` to ``position`` and
    the distance to it. Ties go to the earliest segment."""
    route = _check_route(route)
    p = np.asarray(position, dtype=np.float64)
    if p.shape != (2,) or not np.isfinite(p).all():
        raise ValueError(f'position: expected a finite (2,) point, got {p!r}')
    if len(route) == 1:
        return 0.0, float(np.hypot(*(p - route[0])))
    seg = np.diff(route, axis=0)
    length2 = np.einsum('ij,ij->i', seg, seg)
    frac = np.clip(np.einsum('ij,ij->i', p - route[:-1], seg) / np.maximum(length2, 1e-24),
                   0.0, 1.0)
    closest = route[:-1] + frac[:, None] * seg
    dist = np.hypot(*(closest - p).T)
    k = int(np.argmin(dist))
    arc = arc_lengths(route)
    return float(arc[k] + frac[k] * np.sqrt(length2[k])), float(dist[k])


def locate(route: np.ndarray, position: np.ndarray, lookahead: float) -> RoutePoint:
    """Progress, remaining arc length, sub-goal ``lookahead`` m ahead and offset of
    ``position`` on ``route`` (module docstring)."""
    if not (np.isfinite(lookahead) and lookahead >= 0.0):
        raise ValueError(f'lookahead: must be a finite number >= 0 m, got {lookahead!r}')
    progress, offset = project(route, position)
    total = route_length(route)
    return RoutePoint(progress=progress, remaining=max(total - progress, 0.0),
                      subgoal=point_at(route, progress + lookahead), offset=offset)
