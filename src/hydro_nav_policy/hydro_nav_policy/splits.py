"""The paper's scenario sets as named, fixed lists (Sec. IV-C), so every method meets the same
crowds: each entry's seed is a hash of its name, never drawn at run time.

- ``train``: Environment 1 x SI/USI/RAB/LANE/EOA x rho 0.5/1.0/1.5/2.0 x 100 (2000);
- ``val``: Environment 1 x the five paths x the four training densities x 100 (2000), seeds of
  their own (disjoint from ``train``'s entries): for choosing checkpoints and settings, never
  the test set;
- ``val_layout``: Environment 4 x the five paths x rho 1.5 (the test density) x 100 (500):
  a layout neither trained nor tested on (``scripts/make_road_worlds.py``), so that choosing
  on ``val`` and ``val_layout`` together sees how a model does on a layout it has not seen,
  as the test set asks, without reading the test set;
- ``test``: Environments 2 and 3 x the five paths x rho 1.5 x 100 (1000);
- ``density_train`` / ``density_test``: rho 0, 0.5, 1.0, 1.5, 2.0 on Environment 1 /
  Environments 2 and 3, five paths, 100 each (Table II, Fig. 6);
- ``ethucy``: each shipped ETH/UCY file, 100 crossings;
- ``circle`` / ``square``: CrowdNav's open-space crossings with 5, 10, 20 pedestrians, 100 each.
- ``train_mix``: ``train``'s entries (the same seeds) and open-space crossings, circle and
  square with 5, 10, 20 pedestrians x 100 (600, seeds of their own): to train a policy that
  also crosses open space (2600);
- ``val_open``: circle and square crossings x 5, 10, 20 x 100 (600), seeds of their own
  (disjoint from ``circle``'s, ``square``'s and ``train_mix``'s): to choose such a policy
  without reading the crossings it is tested on.

``per_cell`` keeps the first k entries of every (environment, path, density) cell, for quick
runs that still cover every cell.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from hydro_msgs_py.params import project_path

PATHS = ('SI', 'USI', 'RAB', 'LANE', 'EOA')
#: the road worlds ``config/worlds/env<N>.yaml``: 1 trains, 2 and 3 test, 4 validates
ROAD_WORLDS = (1, 2, 3, 4)
#: the sets a model is chosen on (``scripts/select_checkpoint.py``); never the test set
VALIDATION_SETS = ('val', 'val_layout', 'val_open')
TRAIN_DENSITIES = (0.5, 1.0, 1.5, 2.0)
SWEEP_DENSITIES = (0.0, 0.5, 1.0, 1.5, 2.0)
OPEN_SPACE_SIZES = (5, 10, 20)
#: CrowdNav's open-space crossings (``circle``, ``square``)
OPEN_SPACE_PATHS = ('circle', 'square')
REPEATS = 100
#: the shipped ETH/UCY files, repo-relative (``data/eth_ucy/README.md``: attribution, licence)
ETHUCY_DIR = Path('data') / 'eth_ucy'


@dataclass(frozen=True)
class ScenarioSpec:
    """One evaluation or training episode: where, how crowded, and its fixed seed."""

    split: str
    env: int | str  # 1/2/3, 'open', or an ETH/UCY file path
    path_type: str
    density: float  # rho for road worlds; pedestrian count for open space; 0 for replay
    index: int
    fixed_seed: int | None = None  # the seed itself (``seeded_run``), else one by identity

    @property
    def seed(self) -> int:
        """A 31-bit seed fixed by the entry's identity (or ``fixed_seed``)."""
        if self.fixed_seed is not None:
            return self.fixed_seed
        key = f'{self.split}/{self.env}/{self.path_type}/{self.density:g}/{self.index}'
        return int.from_bytes(hashlib.sha256(key.encode()).digest()[:4], 'little') >> 1

    @property
    def cell(self) -> str:
        """The (environment, path, density) cell, e.g. 'env2/SI/rho1.5' or 'open/circle/n10'."""
        if self.env == 'open':
            return f'open/{self.path_type}/n{self.density:g}'
        env = Path(str(self.env)).stem if isinstance(self.env, str) else f'env{self.env}'
        return f'{env}/{self.path_type}/rho{self.density:g}'


def seeded_run(env: int | str, path_type: str, density: float, seed: int,
               episodes: int) -> list[ScenarioSpec]:
    """The episodes ``sim_node`` runs on one scenario from ``seed`` (episode k from seed + k;
    the main job's ``EPISODES``, ``SEED``): to evaluate in-process what a launch recorded."""
    if episodes < 1 or not 0 <= seed < 2**31 - episodes:
        raise ValueError(f'episodes >= 1 and a seed in [0, 2^31 - episodes) needed, got '
                         f'{episodes}, {seed}')
    return [ScenarioSpec('run', env, path_type, density, k, fixed_seed=seed + k)
            for k in range(episodes)]


def _grid(split: str, envs, paths, densities, per_cell: int) -> list[ScenarioSpec]:
    return [ScenarioSpec(split, e, p, d, i) for e in envs for p in paths for d in densities
            for i in range(per_cell)]


def split(name: str, per_cell: int | None = None) -> list[ScenarioSpec]:
    """The named set (see the module docstring); ``per_cell`` in [1, 100] truncates cells."""
    k = REPEATS if per_cell is None else per_cell
    if not isinstance(k, int) or not 1 <= k <= REPEATS:
        raise ValueError(f'per_cell: must be an integer in [1, {REPEATS}], got {per_cell!r}')
    if name == 'train':
        return _grid(name, (1,), PATHS, TRAIN_DENSITIES, k)
    if name == 'val':
        return _grid(name, (1,), PATHS, TRAIN_DENSITIES, k)
    if name == 'val_layout':
        return _grid(name, (4,), PATHS, (1.5,), k)
    if name == 'test':
        return _grid(name, (2, 3), PATHS, (1.5,), k)
    if name == 'density_train':
        return _grid(name, (1,), PATHS, SWEEP_DENSITIES, k)
    if name == 'density_test':
        return _grid(name, (2, 3), PATHS, SWEEP_DENSITIES, k)
    if name in OPEN_SPACE_PATHS:
        return _grid(name, ('open',), (name,), OPEN_SPACE_SIZES, k)
    if name == 'train_mix':
        return split('train', k) + _grid(name, ('open',), OPEN_SPACE_PATHS, OPEN_SPACE_SIZES, k)
    if name == 'val_open':
        return _grid(name, ('open',), OPEN_SPACE_PATHS, OPEN_SPACE_SIZES, k)
    if name == 'ethucy':
        folder = project_path(ETHUCY_DIR)
        # entries name their file repo-relative: seeds and results do not depend on where the
        # repository lies
        files = sorted(str(ETHUCY_DIR / p.name) for p in folder.glob('*.txt'))
        if not files:
            raise ValueError(f'ethucy: no ETH/UCY files in {folder}')
        return _grid(name, files, ('ethucy',), (0.0,), k)
    raise ValueError(f'unknown scenario set {name!r}; known: {", ".join(SPLIT_NAMES)}')


SPLIT_NAMES = ('train', 'val', 'val_layout', 'test', 'density_train', 'density_test', 'ethucy',
               'circle', 'square', 'train_mix', 'val_open')
