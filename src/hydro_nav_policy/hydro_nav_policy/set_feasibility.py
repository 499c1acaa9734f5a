"""Feasibility of every cell of every named scenario set (``splits.py``).

Each (environment, path, density) cell is checked once with ``core.feasibility``: its
scenario's geometry, route and time limit are the same for every entry of the cell (road
worlds do not change with density or seed, open space only spawns a different crowd), and the
EOA obstacle is checked at its worst placement, whatever the seed. A set whose data is missing
(``ethucy`` without ``data/eth_ucy``) is reported as skipped, never as passed.
"""

from __future__ import annotations

import os
from typing import Any

from hydro_crowd_sim.core.agent import RobotParams
from hydro_crowd_sim.core.feasibility import (
    CORRIDOR,
    EOA_STEP,
    MARGIN,
    TIME_FACTOR,
    Feasibility,
    check_scenario,
)
from hydro_crowd_sim.core.session import scenario_for
from hydro_msgs_py.params import config_dir, project_path
from hydro_nav_policy import splits
from hydro_nav_policy.env import EnvConfig
from hydro_nav_policy.splits import SPLIT_NAMES, split


def check_sets(names: tuple[str, ...] = SPLIT_NAMES, agent_width: float | None = None,
               v_star: float | None = None, dt: float | None = None) -> dict[str, Any]:
    """``{'config': ..., 'sets': {name: {'status', 'cells' | 'reason', 'infeasible'}},
    'summary': ...}``; the agent width (b_y), v* and dt default to ``config/robot.yaml``
    and ``config/env.yaml``."""
    env = EnvConfig.load()
    width = RobotParams.load().rest_width if agent_width is None else agent_width
    v_star = env.reward.v_star if v_star is None else v_star
    dt = env.dt if dt is None else dt
    checked: dict[tuple[str, str], Feasibility] = {}
    sets: dict[str, Any] = {}
    for name in names:
        folder = project_path(splits.ETHUCY_DIR)
        if name == 'ethucy' and not any(folder.glob('*.txt')):
            where = os.path.relpath(folder.resolve(), config_dir().parent)
            sets[name] = {'status': 'skipped', 'reason': f'no ETH/UCY files in {where}',
                          'infeasible': None}
            continue
        specs = split(name, per_cell=1)
        cells = []
        for spec in specs:
            key = (str(spec.env), spec.path_type)
            if key not in checked:
                scenario, _ = scenario_for(spec.env, spec.path_type, spec.density, dt, spec.seed)
                checked[key] = check_scenario(scenario, width, v_star)
            cells.append({'cell': spec.cell, **checked[key].to_dict()})
        sets[name] = {'status': 'checked', 'cells': cells,
                      'infeasible': sum(not c['ok'] for c in cells)}
    done = [s for s in sets.values() if s['status'] == 'checked']
    return {
        'config': {'agent_width': width, 'margin': MARGIN, 'v_star': v_star,
                   'time_factor': TIME_FACTOR, 'corridor': CORRIDOR, 'eoa_step': EOA_STEP,
                   'dt': dt, 'sets': list(names)},
        'sets': sets,
        'summary': {'cells': sum(len(s['cells']) for s in done),
                    'infeasible': sum(s['infeasible'] for s in done),
                    'skipped_sets': [n for n, s in sets.items() if s['status'] == 'skipped']},
    }


def table(report: dict[str, Any]) -> str:
    """A plain-text table of ``check_sets``'s report, one line per cell."""
    lines = [f'{"set":14s} {"cell":24s} {"ok":3s} {"clear m":>7s} {"need m":>6s} '
             f'{"L s":>6s} {"3len/v*":>7s}  reasons']
    for name, s in report['sets'].items():
        if s['status'] == 'skipped':
            lines.append(f'{name:14s} SKIPPED: {s["reason"]}')
            continue
        for c in s['cells']:
            clear = '-' if c['min_clearance'] is None else f'{c["min_clearance"]:.2f}'
            lines.append(f'{name:14s} {c["cell"]:24s} {"yes" if c["ok"] else "NO":3s} '
                         f'{clear:>7s} {c["required_width"]:6.2f} {c["time_limit"]:6.0f} '
                         f'{c["min_time_limit"]:7.1f}  {"; ".join(c["reasons"])}')
    sm = report['summary']
    lines.append(f'{sm["cells"]} cells checked, {sm["infeasible"]} infeasible; skipped sets: '
                 f'{", ".join(sm["skipped_sets"]) or "none"}')
    return '\n'.join(lines)
