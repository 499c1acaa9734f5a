"""Real crowds: ETH/UCY trajectory files replayed as non-reactive pedestrians.

Format (``data/eth_ucy/README.md``): one observation a line, whitespace (tab)
separated ``frame_id ped_id x y``; 10 frames a sample, one sample every 0.4 s; a pedestrian
is present only where it has a line. Any file of that format is accepted, of any length and
density; a malformed line raises ``ValueError`` naming the file and the line number.

Each track is resampled to the simulation step by linear interpolation inside its runs of
consecutive samples, never across a gap (a missing sample) and never extrapolated. Heading
comes from the velocity smoothed over ``smooth_s`` seconds; below ``standing_speed`` the last
heading is kept (a track that starts standing takes its first moving heading). Each track
gets a rest box drawn (seeded) from the pedestrian ranges.

The replay scenario's walkable area is the data's bounding box plus ``margin``; the agent
crosses it through the middle, perpendicular to the crowd's main direction of motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydro_msgs_py.classes import CLASS_ID

from .feasibility import TIME_FACTOR
from .scenario_types import Scenario
from .state import CrowdData
from .world import LabelMap, PedestrianSpec, wall_segments

FRAME_PERIOD = 0.04  # s per frame id unit: 10 frames a 0.4 s sample
SAMPLE_FRAMES = 10


@dataclass(frozen=True, eq=False)
class Tracks:
    """Raw observations of a trajectory file, sorted by (ped_id, frame)."""

    path: str
    frame: np.ndarray  # (M,) float frame ids
    ped: np.ndarray  # (M,) ped ids
    xy: np.ndarray  # (M, 2)


def load_ethucy(path: str | Path) -> Tracks:
    """Parse an ETH/UCY file; malformed lines raise ValueError naming file and line."""
    path = Path(path)
    rows = []
    with path.open() as fh:
        for lineno, line in enumerate(fh, start=1):
            text = line.strip()
            if not text or text.startswith('#'):
                continue
            parts = text.split()
            if len(parts) != 4:
                raise ValueError(f'{path}:{lineno}: expected 4 fields "frame_id ped_id x y", '
                                 f'got {len(parts)}: {text[:60]!r}')
            try:
                vals = [float(p) for p in parts]
            except ValueError:
                raise ValueError(f'{path}:{lineno}: non-numeric field in {text[:60]!r}') from None
            if not all(np.isfinite(vals)):
                raise ValueError(f'{path}:{lineno}: non-finite value in {text[:60]!r}')
            if vals[0] < 0:
                raise ValueError(f'{path}:{lineno}: negative frame id {vals[0]}')
            rows.append(vals)
    if not rows:
        raise ValueError(f'{path}: no observations')
    arr = np.array(rows, dtype=np.float64)
    order = np.lexsort((arr[:, 0], arr[:, 1]))
    arr = arr[order]
    dup = (np.diff(arr[:, 1]) == 0) & (np.diff(arr[:, 0]) == 0)
    if dup.any():
        k = int(np.nonzero(dup)[0][0])
        raise ValueError(f'{path}: pedestrian {arr[k, 1]:g} has two lines for frame '
                         f'{arr[k, 0]:g} (line {int(order[k + 1]) + 1} or earlier)')
    return Tracks(str(path), arr[:, 0], arr[:, 1], arr[:, 2:4])


@dataclass(frozen=True, eq=False)
class Replay:
    """Resampled tracks, stored sample-major (CSR over time steps) for O(present) lookups."""

    dt: float
    n_steps: int
    step_start: np.ndarray  # (T + 1,) offsets into the sample arrays
    slot: np.ndarray  # (S,) track slot of each sample
    position: np.ndarray  # (S, 2)
    velocity: np.ndarray  # (S, 2)
    yaw: np.ndarray  # (S,)
    track_id: np.ndarray  # (P,) original ped ids
    rest_box: np.ndarray  # (P, 3)
    t_offset: float  # s of data skipped at the start of an episode

    @property
    def n_tracks(self) -> int:
        return len(self.track_id)

    def crowd(self, max_waypoints: int = 8) -> CrowdData:
        """One non-reactive slot per track, state at t = 0 (``apply``)."""
        crowd = CrowdData.empty(self.n_tracks, max_waypoints)
        crowd.reactive[:] = False
        crowd.rest_box[:] = self.rest_box
        crowd.box[:] = self.rest_box
        crowd.track_id[:] = self.track_id
        self.apply(crowd, 0.0)
        return crowd

    def apply(self, crowd: CrowdData, t: float) -> None:
        """Set the replayed slots to the data at episode time t (inactive when absent)."""
        k = round((t + self.t_offset) / self.dt)
        crowd.active[: self.n_tracks] = False
        crowd.velocity[: self.n_tracks] = 0.0
        if not 0 <= k < self.n_steps:
            return
        sl = slice(self.step_start[k], self.step_start[k + 1])
        s = self.slot[sl]
        crowd.position[s] = self.position[sl]
        crowd.velocity[s] = self.velocity[sl]
        crowd.yaw[s] = self.yaw[sl]
        crowd.active[s] = True

    def count_at(self, t: float) -> int:
        k = round((t + self.t_offset) / self.dt)
        return int(self.step_start[k + 1] - self.step_start[k]) if 0 <= k < self.n_steps else 0


def _smooth(v: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average along axis 0 with edge-shrinking windows."""
    if width <= 1 or len(v) < 2:
        return v
    c = np.cumsum(np.concatenate([np.zeros((1, v.shape[1])), v]), axis=0)
    i = np.arange(len(v))
    lo = np.maximum(i - width // 2, 0)
    hi = np.minimum(i + width // 2 + 1, len(v))
    return (c[hi] - c[lo]) / (hi - lo)[:, None]


def _headings(vel: np.ndarray, standing_speed: float, last: float | None) -> np.ndarray:
    """Heading of each velocity; keep the previous heading while standing."""
    speed = np.linalg.norm(vel, axis=1)
    moving = speed >= standing_speed
    raw = np.arctan2(vel[:, 1], vel[:, 0])
    if not moving.any():
        return np.full(len(vel), 0.0 if last is None else last)
    idx = np.where(moving, np.arange(len(vel)), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(moving))
    out = np.where(idx >= 0, raw[np.maximum(idx, 0)], raw[first] if last is None else last)
    return out


def resample(
    tracks: Tracks,
    dt: float,
    spec: PedestrianSpec,
    rng: np.random.Generator,
    smooth_s: float = 0.8,
    standing_speed: float = 0.15,
    t_offset: float = 0.0,
) -> Replay:
    """Resample every track to ``dt`` (see module docstring)."""
    if dt <= 0:
        raise ValueError(f'dt must be > 0, got {dt}')
    t_all = tracks.frame * FRAME_PERIOD
    t0 = float(t_all.min())
    n_steps = int(np.floor((t_all.max() - t0) / dt + 1e-9)) + 1
    ids, first_idx = np.unique(tracks.ped, return_index=True)
    bounds = np.append(first_idx, len(tracks.ped))
    width = max(1, round(smooth_s / dt))
    max_gap = SAMPLE_FRAMES * FRAME_PERIOD * 1.5
    steps, slots, pos, vel, yaw = [], [], [], [], []
    for p in range(len(ids)):
        t = t_all[bounds[p] : bounds[p + 1]] - t0
        xy = tracks.xy[bounds[p] : bounds[p + 1]]
        breaks = np.nonzero(np.diff(t) > max_gap)[0] + 1
        last = None
        for run in np.split(np.arange(len(t)), breaks):
            tr, pr = t[run], xy[run]
            k = np.arange(int(np.ceil(tr[0] / dt - 1e-9)), int(np.floor(tr[-1] / dt + 1e-9)) + 1)
            if not len(k):
                continue
            tk = k * dt
            pk = np.stack([np.interp(tk, tr, pr[:, 0]), np.interp(tk, tr, pr[:, 1])], 1)
            if len(tr) > 1:
                seg = np.clip(np.searchsorted(tr, tk, side='right') - 1, 0, len(tr) - 2)
                v_seg = np.diff(pr, axis=0) / np.diff(tr)[:, None]
                vk = v_seg[seg]
            else:
                vk = np.zeros_like(pk)
            vk = _smooth(vk, width)
            hk = _headings(vk, standing_speed, last)
            last = float(hk[-1])
            steps.append(k)
            slots.append(np.full(len(k), p))
            pos.append(pk)
            vel.append(vk)
            yaw.append(hk)
    step = np.concatenate(steps)
    order = np.argsort(step, kind='stable')
    counts = np.bincount(step, minlength=n_steps)
    box = np.stack([rng.uniform(*spec.depth, len(ids)), rng.uniform(*spec.width, len(ids)),
                    rng.uniform(*spec.height, len(ids))], axis=1)
    return Replay(dt, n_steps, np.concatenate([[0], np.cumsum(counts)]),
                  np.concatenate(slots)[order], np.concatenate(pos)[order],
                  np.concatenate(vel)[order], np.concatenate(yaw)[order],
                  ids.astype(np.int64), box, float(t_offset))


def build_replay_scenario(
    path: str | Path,
    dt: float = 0.1,
    seed: int = 0,
    margin: float = 2.0,
    t_offset: float = 0.0,
    time_limit: float | None = None,
    goal_radius: float = 0.5,
    resolution: float = 0.05,
) -> Scenario:
    """A crossing task through the replayed crowd of ``path`` (path_type 'ethucy')."""
    if margin < 0:
        raise ValueError(f'margin must be >= 0, got {margin}')
    tracks = load_ethucy(path)
    spec = PedestrianSpec()
    rp = resample(tracks, dt, spec, np.random.default_rng(seed), t_offset=t_offset)
    lo = tracks.xy.min(0) - margin
    hi = tracks.xy.max(0) + margin
    cells = np.ceil((hi - lo) / resolution).astype(int)
    hi = lo + cells * resolution
    labels = np.full((cells[1], cells[0]), CLASS_ID['sidewalk'], np.uint8)
    labels.setflags(write=False)
    label_map = LabelMap(labels, lo, resolution)
    speed = np.linalg.norm(rp.velocity, axis=1) > 0.3
    flow = np.abs(rp.velocity[speed]).mean(0) if speed.any() else np.array([1.0, 0.0])
    c = 0.5 * (lo + hi)
    inset = min(margin, 1.0) if margin > 0 else 0.0
    if flow[0] >= flow[1]:  # crowd mostly moves along x: cross along y
        start, goal = np.array([c[0], lo[1] + inset]), np.array([c[0], hi[1] - inset])
    else:
        start, goal = np.array([lo[0] + inset, c[1]]), np.array([hi[0] - inset, c[1]])
    d = goal - start
    length = float(np.linalg.norm(d))
    # TIME_FACTOR s per m (L >= 3 x length / v* at v* = 1 m/s, core/feasibility.py) + 10 s
    limit = time_limit if time_limit is not None else math.ceil(TIME_FACTOR * length + 10.0)
    return Scenario(
        name=f'ethucy_{Path(path).stem}',
        env_id='ethucy',
        path_type='ethucy',
        geometry=wall_segments(label_map),
        walkable_area=float(labels.size) * resolution**2,
        agent_start=np.array([*start, np.arctan2(d[1], d[0])]),
        agent_goal=goal,
        goal_radius=goal_radius,
        agent_route=np.stack([start, goal]),
        time_limit=float(limit),
        dt=float(dt),
        bounds=np.array([*lo, *hi]),
        label_map=label_map,
        pedestrians=spec,
        crowd_layout='replay',
        replay=rp,
    )


__all__ = ['Replay', 'Tracks', 'build_replay_scenario', 'load_ethucy',
           'resample']
