#!/usr/bin/env python3
"""Pre-train the feature extractor FE_r (Eq. 1): one autoencoder per semantic sensor.

The command line over ``hydro_nav_policy.encoder_training`` (its docstring says how the
images are collected and the encoders trained). Writes the encoders
(``models/encoder_<sensor>.pt`` + ``.json``), ``results/encoder/pretrain.json`` (command,
config, git rev, metrics) and a picture of held-out images and their reconstructions
(``--figure``); the same seed gives the same data and, on the same torch build and thread
count, the same weights.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import fields
from pathlib import Path

import torch as th
from results_io import REPO, write_results

from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_msgs_py.provenance import provenance, repo_relative
from hydro_nav_policy.encoder_training import (
    PretrainConfig,
    SensorTraining,
    collect,
    image_shapes,
    reconstruction_figure,
    train_all,
)
from hydro_nav_policy.feature_extractor import CODES, MODELS_DIR, SENSORS, save_encoder
from hydro_nav_policy.splits import PATHS, TRAIN_DENSITIES

D = PretrainConfig  # the defaults


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seed', type=int, default=D.seed)
    ap.add_argument('--episodes', type=int, default=D.episodes,
                    help='per (path, density); last held out')
    ap.add_argument('--steps', type=int, default=D.steps, help='simulator steps per episode')
    ap.add_argument('--every', type=int, default=D.every, help='render every N steps')
    ap.add_argument('--look-around', type=float, default=D.look_around,
                    help='heading bias spread, rad')
    ap.add_argument('--restart-episodes', action='store_true',
                    help='restart an episode that ended (collision, goal) instead of walking on')
    ap.add_argument('--batch', type=int, default=D.batch)
    ap.add_argument('--lr', type=float, default=D.lr)
    for sensor in SENSORS:
        own = getattr(D, sensor)
        ap.add_argument(f'--{sensor}-features', type=int, default=own.features,
                        help=f'r of the {sensor} encoder')
        ap.add_argument(f'--{sensor}-channels', type=int, nargs='+', default=list(own.channels),
                        help='widths of its stride-2 convolutions')
        ap.add_argument(f'--{sensor}-code', choices=CODES, default=own.code,
                        help='dense: a linear layer to r; spatial: r / cells values per cell '
                             'of the last conv map')
        ap.add_argument(f'--{sensor}-weight-power', type=float, default=own.weight_power,
                        help='class weights = frequency^-power (0: plain cross-entropy)')
        ap.add_argument(f'--{sensor}-epochs', type=int, default=own.epochs)
    ap.add_argument('--threads', type=int, default=2, help='torch.set_num_threads')
    ap.add_argument('--config', type=Path, default=None, help='sensors.yaml (default config/)')
    ap.add_argument('--models-dir', type=Path, default=MODELS_DIR,
                    help='default: the shipped encoders, which models/default_policy links to '
                         '(encoders.sha256 pins them); write elsewhere to compare')
    ap.add_argument('--results', type=Path, default=REPO / 'results/encoder/pretrain.json')
    ap.add_argument('--figure', type=Path, default=REPO / 'docs/sensors/encoder_reconstruction.png',
                    help='held-out images and their reconstructions')
    args = ap.parse_args()
    sensors = SensorsConfig.load(args.config)
    try:
        per_sensor = {sensor: SensorTraining(sensor, **{
            f.name: getattr(args, f'{sensor}_{f.name}') for f in fields(SensorTraining)
            if f.name != 'sensor'}) for sensor in SENSORS}
        cfg = PretrainConfig(**{f.name: getattr(args, f.name) for f in fields(PretrainConfig)
                                if f.name not in SENSORS}, **per_sensor)
        for settings in per_sensor.values():  # the architecture fits the configured images
            settings.spec(*image_shapes(sensors)[settings.sensor])
    except ValueError as err:
        ap.error(str(err))

    th.set_num_threads(args.threads)
    t0 = time.perf_counter()
    data = collect(cfg, sensors)
    t_collect = time.perf_counter() - t0
    args.models_dir.mkdir(parents=True, exist_ok=True)
    config = {
        'args': {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        'sensors': {'camera': vars(sensors.camera), 'bev': vars(sensors.bev),
                    'prisms': vars(sensors.prisms)},
        'scenarios': {'env': 1, 'path_types': list(PATHS),
                      'densities': list(TRAIN_DENSITIES)},
        'torch': str(th.__version__),
    }
    # taken before training: the run rewrites the tracked encoders and figure
    header = provenance(repo_relative(config, REPO))  # paths inside the repo: relative
    summary = {'images': {split: len(d['fpv']) for split, d in data.items()},
               'collect_seconds': t_collect, 'sensors': {}}
    samples = {}
    for trained in train_all(data, cfg):
        meta = {**header, 'images': summary['images'], 'metrics': trained.metrics}
        pt = args.models_dir / f'encoder_{trained.sensor}.pt'
        save_encoder(pt, trained.model.encoder, meta)
        pt.with_suffix('.json').write_text(json.dumps(meta, indent=2) + '\n')
        summary['sensors'][trained.sensor] = trained.metrics
        samples[trained.sensor] = trained.samples
        print(f'{trained.sensor}: held-out pixel accuracy {trained.metrics["pixel_accuracy"]:.4f}, '
              f'mIoU {trained.metrics["mean_iou"]:.4f} -> {pt}')
    reconstruction_figure(args.figure, samples)
    print(f'wrote {write_results(args.results, config, header=header, **summary)} and '
          f'{args.figure}')


if __name__ == '__main__':
    main()
