"""Road worlds from YAML: semantic layers, walkable area S_ped, walls, crosswalks, walk graph.

A world file (``config/worlds/env<N>.yaml``) holds one *site* per path type (SI, USI, RAB,
LANE, EOA). A site is a local map: semantic layers painted in file order (later layers cover
earlier ones: the painter's algorithm), crosswalks, a pedestrian walk graph, vehicle lanes,
pedestrian signals and the agent's task. Schema (every key is checked; see
``config/worlds/README.md``)::

    env_id: 1                         dt: 0.1 (s, > 0)       resolution: 0.05 (m per cell)
    pedestrians: {depth: [a, b], width: [a, b], height: [a, b], speed: [a, b]}
    sites:
      SI:
        bounds: [xmin, ymin, xmax, ymax]
        layers: [{class: road, rect: [x0, y0, x1, y1]} | {class: c, polygon: [[x, y], ...]}
                 | {class: c, circle: {center: [x, y], radius: r}}
                 | {class: c, ring: {center: [x, y], r_in: a, r_out: b}}, ...]
        crosswalks: [{id: n, rect|polygon: ..., signal: group-name (optional)}, ...]
        signals: {cycle: 40, groups: {name: [[t0, t1], ...]}}        (optional)
        lanes: [{path: [[x, y] | {arc: {...}}, ...], closed: false, speed: 6, count: 2,
                 vehicle: [length, width, height], stops: [{at: [x, y], signal: g}]}]
        walk_graph: {nodes: {name: [x, y] | [x, y, jitter_radius]}, edges: [[a, b], ...],
                     portals: [name, ...]}
        agent: {start: [x, y, yaw], goal: [x, y], route: [[x, y], ...], goal_radius: 0.5,
                time_limit: 60}
        eoa: {appear_time: [t0, t1], ahead: [d0, d1], size: [l, w, h]}  (EOA)

S_ped (sidewalk + crosswalk cells not covered by buildings, obstacles or vegetation) is
measured on a raster at ``resolution`` (default 5 cm): a cell belongs to a shape when its
centre does (exact discs and rings, even-odd test for polygons, slicing for rectangles), and
the area is the cell count times the cell area: exact for axis-aligned layouts on the grid,
within a fraction of a percent for curved ones.

This module holds the schema's pieces (shapes, raster, walls, crosswalks, walk graph);
``road.build_road_scenario`` puts a site together into a ``Scenario``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hydro_msgs_py.classes import CLASS_ID

from .config_check import Node
from .geometry2d import crossing_edges, points_in_polygon
from .state import StaticGeometry

WALKABLE_CLASSES: tuple[str, ...] = ('sidewalk', 'crosswalk')
LAYER_CLASSES: tuple[str, ...] = (
    'road', 'sidewalk', 'crosswalk', 'building', 'obstacle', 'vegetation', 'unknown'
)
CIRCLE_SEGMENTS = 180
BOUNDS_TOLERANCE = 1e-6  # m: a layer may end on the bounds, not beyond them


@dataclass(frozen=True, eq=False)
class LabelMap:
    """A top-down raster of class ids; cell (row, col) covers x0 + col*res, y0 + row*res."""

    labels: np.ndarray  # (H, W) uint8, row index grows with y
    origin: np.ndarray  # (2,) x0, y0 of the lower-left corner
    resolution: float  # m per cell

    def cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, inside) of world points (N, 2)."""
        rc = np.floor((points - self.origin) / self.resolution).astype(np.int64)
        h, w = self.labels.shape
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < w) & (rc[:, 1] >= 0) & (rc[:, 1] < h)
        return np.clip(rc[:, 1], 0, h - 1), np.clip(rc[:, 0], 0, w - 1), inside

    def class_at(self, points: np.ndarray) -> np.ndarray:
        """(N,) uint8 class id under each point; 'unknown' outside the map."""
        row, col, inside = self.cells(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        out = self.labels[row, col].copy()
        out[~inside] = CLASS_ID['unknown']
        return out

    def walkable(self) -> np.ndarray:
        """(H, W) bool mask of S_ped."""
        return np.isin(self.labels, [CLASS_ID[c] for c in WALKABLE_CLASSES])

    def is_walkable(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: the points lie on sidewalk or crosswalk."""
        ids = self.class_at(points)
        return np.isin(ids, [CLASS_ID[c] for c in WALKABLE_CLASSES])

    def cell_centers(self, mask: np.ndarray) -> np.ndarray:
        """(M, 2) world coordinates of the centres of the True cells of ``mask``."""
        rows, cols = np.nonzero(mask)
        return self.origin + (np.stack([cols, rows], 1) + 0.5) * self.resolution


@dataclass(frozen=True, eq=False)
class Crosswalk:
    """A crosswalk polygon, its pedestrian signal group (None: unsignalized) and its gates."""

    id: str
    polygon: np.ndarray  # (V, 2)
    signal: str | None
    gates: np.ndarray  # (G, 2, 2) edges shared with the sidewalk (closed on red)

    def contains(self, points: np.ndarray) -> np.ndarray:
        return points_in_polygon(np.asarray(points, dtype=np.float64).reshape(-1, 2), self.polygon)


@dataclass(frozen=True, eq=False)
class WalkGraph:
    """Pedestrian walk graph: nodes, edges, portals, and all-pairs shortest-path next hops."""

    names: tuple[str, ...]
    nodes: np.ndarray  # (V, 2)
    jitter: np.ndarray  # (V,) radius a waypoint may be moved around its node, m
    edges: np.ndarray  # (E, 2) int
    portals: np.ndarray  # (P,) int, where pedestrians enter and leave
    portal_p: np.ndarray  # (P,) probability of each portal as a destination
    next_hop: np.ndarray  # (V, V) int, next node on a shortest path i -> j
    dist: np.ndarray  # (V, V) shortest path length
    visible: np.ndarray  # (V, V) bool: straight leg clear by the larger jitter radius

    def path(self, i: int, j: int) -> list[int]:
        """Node indices of a shortest path from i to j (both included)."""
        out = [i]
        while out[-1] != j:
            out.append(int(self.next_hop[out[-1], j]))
        return out


@dataclass(frozen=True)
class PedestrianSpec:
    """Ranges the pedestrians' rest boxes and desired speeds are drawn from (uniform)."""

    depth: tuple[float, float] = (0.22, 0.32)  # b_x, m
    width: tuple[float, float] = (0.40, 0.52)  # b_y, m
    height: tuple[float, float] = (1.55, 1.90)  # b_z, m
    speed: tuple[float, float] = (1.0, 1.5)  # m/s

    @property
    def max_radius(self) -> float:
        """Circumscribed radius of the largest possible rest box."""
        return 0.5 * float(np.hypot(self.depth[1], self.width[1]))


@dataclass(frozen=True, eq=False)
class EoaSpec:
    """The Emergency Obstacle Avoidance obstacle: when it appears, and how far ahead of the
    agent on its route."""

    appear_time: tuple[float, float]  # s, uniform
    ahead: tuple[float, float]  # m along the route beyond the agent when it appears, uniform
    size: np.ndarray  # (3,) length (across the route), width (along), height


def parse_pedestrians(node: Node) -> PedestrianSpec:
    """PedestrianSpec from a ``pedestrians:`` mapping (all keys optional)."""
    node.mapping(['depth', 'width', 'height', 'speed'])
    d = PedestrianSpec()
    return PedestrianSpec(
        depth=node.get('depth', list(d.depth)).interval(0.05, 1.0),
        width=node.get('width', list(d.width)).interval(0.05, 1.5),
        height=node.get('height', list(d.height)).interval(0.3, 2.5),
        speed=node.get('speed', list(d.speed)).interval(0.0, 3.0),
    )


@dataclass(frozen=True, eq=False)
class Shape:
    """A layer shape: its outline polygon (V, 2) and, for discs and rings, the exact circle."""

    polygon: np.ndarray
    center: np.ndarray | None = None  # disc / ring
    r_in: float = 0.0
    r_out: float = 0.0

    def mask(self, centers_x: np.ndarray, centers_y: np.ndarray) -> np.ndarray:
        """(H, W) bool: which cell centres (x along columns, y along rows) the shape covers."""
        if self.center is not None:
            d2 = (centers_x[None, :] - self.center[0]) ** 2 + (centers_y[:, None]
                                                               - self.center[1]) ** 2
            return (d2 < self.r_out**2) & (d2 >= self.r_in**2)
        lo, hi = self.polygon.min(0), self.polygon.max(0)
        out = np.zeros((len(centers_y), len(centers_x)), bool)
        cols = np.nonzero((centers_x >= lo[0]) & (centers_x < hi[0]))[0]
        rows = np.nonzero((centers_y >= lo[1]) & (centers_y < hi[1]))[0]
        if not len(cols) or not len(rows):
            return out
        sub = out[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
        if len(self.polygon) == 4 and _axis_aligned(self.polygon):
            sub[:] = True
        else:
            gx, gy = np.meshgrid(centers_x[cols], centers_y[rows])
            pts = np.stack([gx.ravel(), gy.ravel()], 1)
            sub[:] = points_in_polygon(pts, self.polygon).reshape(sub.shape)
        return out


def _axis_aligned(poly: np.ndarray) -> bool:
    d = np.diff(np.concatenate([poly, poly[:1]]), axis=0)
    return bool(np.all((np.abs(d[:, 0]) < 1e-12) | (np.abs(d[:, 1]) < 1e-12)))


def parse_shape(node: Node) -> Shape:
    """One shape entry: exactly one of rect / polygon / circle / ring."""
    kinds = [k for k in ('rect', 'polygon', 'circle', 'ring') if node.has(k)]
    if len(kinds) != 1:
        raise node.error('expected exactly one of rect, polygon, circle, ring')
    kind = kinds[0]
    sub = node.get(kind)
    if kind == 'rect':
        x0, y0, x1, y1 = sub.vector(4)
        if x1 <= x0 or y1 <= y0:
            raise sub.error(f'expected [xmin, ymin, xmax, ymax] with max > min, got {sub.value}')
        return Shape(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
    if kind == 'polygon':
        poly = sub.points(3)
        crossing = crossing_edges(poly)
        if crossing is not None:
            i, j = crossing
            raise sub.error(f'the polygon crosses itself: edge {i} ({poly[i].tolist()} -> '
                            f'{poly[(i + 1) % len(poly)].tolist()}) meets edge {j}')
        return Shape(poly)
    ang = np.linspace(0, 2 * np.pi, CIRCLE_SEGMENTS, endpoint=False)
    unit = np.stack([np.cos(ang), np.sin(ang)], 1)
    if kind == 'circle':
        sub.mapping(['center', 'radius'])
        c, r = sub.get('center').vector(2), sub.get('radius').number(0, lo_open=True)
        return Shape(c + r * unit, c, 0.0, r)
    sub.mapping(['center', 'r_in', 'r_out'])
    c = sub.get('center').vector(2)
    r_in = sub.get('r_in').number(0, lo_open=True)
    r_out = sub.get('r_out').number(r_in, lo_open=True)
    return Shape(c + r_out * unit, c, r_in, r_out)


def inside_bounds(shape: Shape, bounds: np.ndarray, node: Node) -> Shape:
    """``shape`` if its outline lies within the site's bounds, else a ConfigError naming it."""
    lo, hi = shape.polygon.min(0), shape.polygon.max(0)
    if (lo < bounds[:2] - BOUNDS_TOLERANCE).any() or (hi > bounds[2:] + BOUNDS_TOLERANCE).any():
        raise node.error(f'the shape spans [{lo[0]:g}, {lo[1]:g}, {hi[0]:g}, {hi[1]:g}], outside '
                         f'the site bounds {bounds.tolist()}')
    return shape


def rasterize(bounds: np.ndarray, res: float, layers: list[tuple[int, Shape]]) -> LabelMap:
    """LabelMap of the layers (class id, shape) painted in order over 'unknown'; a cell takes
    the class of the last shape containing its centre."""
    origin = bounds[:2].astype(np.float64)
    w = round((bounds[2] - bounds[0]) / res)
    h = round((bounds[3] - bounds[1]) / res)
    cx = origin[0] + (np.arange(w) + 0.5) * res
    cy = origin[1] + (np.arange(h) + 0.5) * res
    labels = np.full((h, w), CLASS_ID['unknown'], np.uint8)
    for cid, shape in layers:
        labels[shape.mask(cx, cy)] = cid
    labels.setflags(write=False)
    return LabelMap(labels, origin, res)


def walkable_clearance(label_map: LabelMap) -> np.ndarray:
    """(H, W) float: distance in cells from each cell centre to the nearest cell off S_ped
    (outside the map counts as off), by an exact Euclidean distance transform."""
    mask = np.pad(label_map.walkable().astype(np.uint8), 1)
    return cv2.distanceTransform(mask, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]


def eroded_walkable(label_map: LabelMap, radius: float, clearance=None) -> np.ndarray:
    """(H, W) bool: S_ped eroded by ``radius``: every point within ``radius`` of a True cell's
    centre lies on S_ped (one cell of margin for the corners of the cells)."""
    if clearance is None:
        clearance = walkable_clearance(label_map)
    return clearance >= radius / label_map.resolution + 1.0


def wall_segments(label_map: LabelMap, simplify_px: float = 1.0) -> StaticGeometry:
    """Wall segments around S_ped from the raster's contours, each tagged with the class of the
    non-walkable side (road kerb, building face, obstacle edge, 'unknown' at the map edge)."""
    mask = label_map.walkable().astype(np.uint8)
    mask = np.pad(mask, 1)  # walkable cells on the map edge get a closing wall
    contours, _ = cv2.findContours(mask, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    segs = []
    for cnt in contours:
        if len(cnt) < 2:
            continue
        poly = cv2.approxPolyDP(cnt, simplify_px, True)[:, 0, :].astype(np.float64)
        if len(poly) < 2:
            continue
        # contour points are boundary cells (padded): cell centre in world coordinates
        pts = label_map.origin + (poly - 1 + 0.5) * label_map.resolution
        segs.append(np.stack([pts, np.roll(pts, -1, axis=0)], axis=1))
    if not segs:
        return StaticGeometry(np.zeros((0, 2, 2)), np.zeros(0, np.uint8))
    walls = np.concatenate(segs)
    walls = walls[np.linalg.norm(walls[:, 1] - walls[:, 0], axis=1) > 1e-9]
    return StaticGeometry(walls, _outer_class(label_map, walls))


def _outer_class(label_map: LabelMap, walls: np.ndarray) -> np.ndarray:
    """Class id of the non-walkable side of each wall (probed 1.5 cells off its midpoint)."""
    mid = walls.mean(axis=1)
    d = walls[:, 1] - walls[:, 0]
    n = np.stack([-d[:, 1], d[:, 0]], 1) / np.linalg.norm(d, axis=1, keepdims=True)
    off = 1.5 * label_map.resolution
    a, b = label_map.class_at(mid + off * n), label_map.class_at(mid - off * n)
    walk = [CLASS_ID[c] for c in WALKABLE_CLASSES]
    return np.where(np.isin(a, walk), b, a).astype(np.uint8)


def crosswalk_gates(label_map: LabelMap, poly: np.ndarray) -> np.ndarray:
    """Edges of a crosswalk polygon whose outside neighbour is sidewalk (where people enter)."""
    edges = np.stack([poly, np.roll(poly, -1, axis=0)], axis=1)
    mid = edges.mean(axis=1)
    d = edges[:, 1] - edges[:, 0]
    n = np.stack([-d[:, 1], d[:, 0]], 1) / np.linalg.norm(d, axis=1, keepdims=True)
    off = 2.0 * label_map.resolution
    outside = np.where(points_in_polygon(mid + off * n, poly)[:, None], -n, n)
    return edges[label_map.class_at(mid + off * outside) == CLASS_ID['sidewalk']]


def segment_walkable(label_map: LabelMap, a: np.ndarray, b: np.ndarray) -> bool:
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / label_map.resolution)) + 1)
    t = np.linspace(0, 1, n)[:, None]
    return bool(label_map.is_walkable(a + t * (b - a)).all())


def parse_walk_graph(node: Node, label_map: LabelMap) -> WalkGraph:
    """WalkGraph from YAML; every node and edge must lie on S_ped and the graph be connected."""
    node.mapping(['nodes', 'edges', 'portals', 'portal_weights'])
    names, pts, jit = [], [], []
    for name, v in node.get('nodes').items():
        vals = v.seq()
        if len(vals) not in (2, 3):
            raise v.error('expected [x, y] or [x, y, jitter_radius]')
        names.append(name)
        pts.append([vals[0].number(), vals[1].number()])
        jit.append(vals[2].number(0.0, 10.0) if len(vals) == 3 else 0.3)
    pts_a = np.array(pts, dtype=np.float64).reshape(-1, 2)
    bad = ~label_map.is_walkable(pts_a)
    if bad.any():
        raise node.error(f'node(s) {[names[i] for i in np.nonzero(bad)[0]]} not on S_ped', 'nodes')
    index = {n: i for i, n in enumerate(names)}

    def lookup(item: Node) -> int:
        name = item.string()
        if name not in index:
            raise item.error(f'unknown node {name!r}')
        return index[name]

    edges = []
    for e in node.get('edges').seq(1):
        a, b = (lookup(x) for x in e.seq(2))
        if not segment_walkable(label_map, pts_a[a], pts_a[b]):
            raise e.error(f'edge {names[a]}-{names[b]} leaves S_ped (crosses a non-walkable cell)')
        edges.append((a, b))
    portals = np.array([lookup(p) for p in node.get('portals').seq(2)], dtype=np.int64)
    wnode = node.get('portal_weights', [1.0] * len(portals))
    weights = np.array([w.number(0.0) for w in wnode.seq()])
    if len(weights) != len(portals) or weights.sum() <= 0:
        raise wnode.error(f'expected {len(portals)} weights >= 0 with a positive sum')
    ring = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    for i, (pt, r) in enumerate(zip(pts_a, jit, strict=True)):
        disc = pt + r * np.stack([np.cos(ring), np.sin(ring)], 1)
        if r > 0 and not label_map.is_walkable(disc).all():
            raise node.error(f'jitter radius {r} of node {names[i]!r} reaches off S_ped', 'nodes')
    v = len(names)
    dist = np.full((v, v), np.inf)
    np.fill_diagonal(dist, 0.0)
    nxt = np.tile(np.arange(v), (v, 1))
    for a, b in edges:
        d = float(np.linalg.norm(pts_a[a] - pts_a[b]))
        dist[a, b] = dist[b, a] = d
    for k in range(v):  # Floyd-Warshall with next-hop table
        better = dist[:, k : k + 1] + dist[k : k + 1, :] < dist
        dist = np.where(better, dist[:, k : k + 1] + dist[k : k + 1, :], dist)
        nxt = np.where(better, nxt[:, k : k + 1], nxt)
    if not np.isfinite(dist).all():
        unreachable = names[int(np.nonzero(~np.isfinite(dist[0]))[0][0])]
        raise node.error(f'walk graph is not connected ({names[0]!r} cannot reach {unreachable!r})')
    jit_a = np.array(jit)
    visible = _clear_sight(label_map, pts_a, jit_a)
    for e, (a, b) in zip(node.get('edges').seq(1), edges, strict=True):
        if not visible[a, b]:
            r = max(jit_a[a], jit_a[b])
            raise e.error(f'edge {names[a]}-{names[b]}: a leg moved by the jitter radius {r} m '
                          'would leave S_ped; use smaller jitter radii or move the nodes')
    return WalkGraph(tuple(names), pts_a, jit_a, np.array(edges, np.int64), portals,
                     weights / weights.sum(), nxt, dist, visible)


def _clear_sight(label_map: LabelMap, nodes: np.ndarray, jitter: np.ndarray) -> np.ndarray:
    """(V, V) bool: the leg i -> j lies in S_ped eroded by max(jitter_i, jitter_j), so any
    leg between points within those radii of the nodes stays on S_ped."""
    v = len(nodes)
    out = np.eye(v, dtype=bool)
    radius = np.maximum(jitter[:, None], jitter[None, :])
    clearance = walkable_clearance(label_map)
    for r in np.unique(radius):
        mask = eroded_walkable(label_map, float(r), clearance)
        lm = LabelMap(mask.astype(np.uint8) * CLASS_ID['sidewalk'], label_map.origin,
                      label_map.resolution)
        i, j = np.nonzero(np.triu(radius == r, k=1))
        if not len(i):
            continue
        longest = float(np.linalg.norm(nodes[j] - nodes[i], axis=1).max())
        t = np.linspace(0.0, 1.0, int(np.ceil(longest / label_map.resolution)) + 2)
        pts = nodes[i][:, None] + t[None, :, None] * (nodes[j] - nodes[i])[:, None]
        clear = lm.is_walkable(pts.reshape(-1, 2)).reshape(len(i), len(t)).all(1)
        out[i, j] = out[j, i] = clear
    return out


def parse_eoa(node: Node) -> EoaSpec:
    node.mapping(['appear_time', 'ahead', 'size'])
    size = node.get('size', [1.2, 0.6, 1.0]).vector(3)
    if (size <= 0).any():
        raise node.error(f'sizes must be > 0, got {size.tolist()}', 'size')
    return EoaSpec(
        appear_time=node.get('appear_time').interval(0.0),
        ahead=node.get('ahead').interval(0.5, 100.0),
        size=size,
    )
