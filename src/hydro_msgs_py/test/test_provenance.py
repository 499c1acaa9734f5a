"""Results files hold repo-relative paths (hydro_msgs_py.provenance.repo_relative)."""

from pathlib import Path

from hydro_msgs_py.provenance import repo_relative


def test_paths_inside_the_repository_become_relative_and_others_stay():
    root = Path('/home/u/hydro-nav')
    value = {
        'model': '/home/u/hydro-nav/results/train/run/checkpoints/../encoders/fpv.pt',
        'command': 'python scripts/evaluate.py --model /home/u/hydro-nav/runs/a/model.zip',
        'outside': '/data/eth_ucy/zara.txt',
        'sibling': '/home/u/hydro-navigation/x',
        'list': ['/home/u/hydro-nav', 3, None],
        'number': 1.5,
    }
    assert repo_relative(value, root) == {
        'model': 'results/train/run/encoders/fpv.pt',
        'command': 'python scripts/evaluate.py --model runs/a/model.zip',
        'outside': '/data/eth_ucy/zara.txt',
        'sibling': '/home/u/hydro-navigation/x',
        'list': ['.', 3, None],
        'number': 1.5,
    }
