#!/usr/bin/env python3
"""Pre-train the feature extractor FE_r (Eq. 1): one autoencoder per semantic sensor.

Images are collected by stepping the Simulator over the training scenarios (Environment 1,
the five path types, densities 0.5 / 1.0 / 1.5 / 2.0): ``--episodes`` episodes per
(path, density) walk the agent along its route with a seeded heading bias and render both
sensors every ``--every`` steps. The last episode of each (path, density) is held out. Each
autoencoder is trained with class-weighted cross-entropy on the one-hot labels (weights
frequency^-0.5 by default, so that small classes count), then pixel accuracy and
mean IoU (over the classes present in the held-out labels or predictions) are measured on
the held-out images. Writes the encoders (``models/encoder_<sensor>.pt`` + ``.json``) and
``results/encoder/pretrain.json`` (command, config, git rev, metrics) and a picture of
held-out images and their reconstructions (``--figure``); the same seed gives
the same data and, on the same torch build and thread count, the same weights.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import matplotlib
import numpy as np
import torch as th
from torch.nn import functional as F  # noqa: N812
from tqdm import tqdm

matplotlib.use('Agg')
sys.path.insert(0, str(Path(__file__).resolve().parent))
import matplotlib.pyplot as plt
from results_io import REPO, write_results
from sensor_scenes import TRAIN_DENSITIES, TRAIN_PATH_TYPES, walk_episode

from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_msgs_py.classes import CLASS_NAME, NUM_CLASSES, colorize
from hydro_msgs_py.provenance import provenance
from hydro_nav_policy.feature_extractor import (
    MODELS_DIR,
    SENSORS,
    EncoderSpec,
    SemanticAutoencoder,
    save_encoder,
)


def collect(args: argparse.Namespace, cfg: SensorsConfig) -> dict[str, dict[str, np.ndarray]]:
    """{'train' | 'heldout': {'fpv': (N, H, W), 'bev': (N, H, W)}} uint8 class ids."""
    data = {split: {s: [] for s in SENSORS} for split in ('train', 'heldout')}
    combos = [(p, d) for p in TRAIN_PATH_TYPES for d in TRAIN_DENSITIES]
    bar = tqdm(total=len(combos) * args.episodes, desc='collect', unit='episode')
    for ci, (path_type, density) in enumerate(combos):
        sc = build_scenario(1, path_type)
        sensors = SemanticSensors(sc, cfg)
        sim = Simulator(sc, SimConfig(density=density))
        for ep in range(args.episodes):
            split = 'heldout' if ep == args.episodes - 1 else 'train'
            seed = args.seed * 100_000 + ci * 100 + ep
            for s in walk_episode(sim, seed, args.steps, args.every, args.look_around,
                                  restart_on_end=args.restart_episodes):
                fpv, bev = sensors.render(s.agent.data, s.crowd, s.obstacles, s.t)
                data[split]['fpv'].append(fpv)
                data[split]['bev'].append(bev)
            bar.update()
    bar.close()
    return {split: {s: np.stack(v) for s, v in d.items()} for split, d in data.items()}


def class_weights(labels: np.ndarray, power: float) -> th.Tensor:
    """frequency^-power, normalised to a pixel-weighted mean of 1; absent classes 0."""
    freq = np.bincount(labels.ravel(), minlength=NUM_CLASSES).astype(np.float64)
    freq /= freq.sum()
    w = np.where(freq > 0, np.maximum(freq, 1e-12) ** -power, 0.0)
    return th.tensor(w / (w * freq).sum(), dtype=th.float32)


def predict(model: SemanticAutoencoder, images: np.ndarray, batch: int) -> np.ndarray:
    model.eval()
    out = []
    with th.no_grad():
        for k in range(0, len(images), batch):
            x = th.from_numpy(images[k : k + batch])
            out.append(model(x).argmax(1).numpy().astype(np.uint8))
    model.train()
    return np.concatenate(out)


def segmentation_metrics(pred: np.ndarray, truth: np.ndarray) -> dict:
    """Pixel accuracy, per-class IoU and their mean over classes present in either."""
    iou = {}
    for c in range(NUM_CLASSES):
        p, t = pred == c, truth == c
        union = int((p | t).sum())
        if union:
            iou[CLASS_NAME[c]] = float((p & t).sum() / union)
    return {'pixel_accuracy': float((pred == truth).mean()),
            'mean_iou': float(np.mean(list(iou.values()))), 'iou': iou}  # fmt: skip


def train_one(sensor: str, train: np.ndarray, heldout: np.ndarray, args: argparse.Namespace,
              gen: th.Generator) -> tuple[SemanticAutoencoder, dict]:  # fmt: skip
    h, w = train.shape[1:]
    spec = EncoderSpec(sensor=sensor, height=h, width=w, features=args.features,
                       channels=tuple(args.channels))  # fmt: skip
    th.manual_seed(int(th.randint(0, 2**31 - 1, (1,), generator=gen)))
    model = SemanticAutoencoder(spec)
    opt = th.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps_per_epoch = int(np.ceil(len(train) / args.batch))
    sched = th.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr,
                                             total_steps=args.epochs * steps_per_epoch)
    weights = class_weights(train, args.weight_power)
    data = th.from_numpy(train)
    bar = tqdm(total=args.epochs * steps_per_epoch, desc=f'train {sensor}', unit='batch')
    for epoch in range(args.epochs):
        order = th.randperm(len(train), generator=gen)
        total = 0.0
        for k in range(steps_per_epoch):
            x = data[order[k * args.batch : (k + 1) * args.batch]]
            loss = F.cross_entropy(model(x), x.long(), weight=weights)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss)
            bar.update()
        bar.set_postfix(epoch=epoch + 1, loss=f'{total / steps_per_epoch:.4f}')
    bar.close()
    metrics = segmentation_metrics(predict(model, heldout, 256), heldout)
    metrics['train_pixel_accuracy'] = segmentation_metrics(
        predict(model, train[:1000], 256), train[:1000])['pixel_accuracy']  # fmt: skip
    metrics['final_train_loss'] = total / steps_per_epoch
    return model, metrics


def reconstruction_figure(path: Path, samples: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """PNG: per sensor, held-out images (top) above their reconstructions (bottom)."""
    n = max(len(v[0]) for v in samples.values())
    fig, axes = plt.subplots(2 * len(samples), n, figsize=(1.6 * n, 3.4 * len(samples)),
                             squeeze=False)  # fmt: skip
    for k, (sensor, (truth, pred)) in enumerate(samples.items()):
        for j in range(n):
            for row, img, what in ((2 * k, truth, 'labels'), (2 * k + 1, pred, 'decoded')):
                ax = axes[row, j]
                ax.imshow(colorize(img[j]), interpolation='nearest')
                ax.set_xticks([])
                ax.set_yticks([])
                if j == 0:
                    ax.set_ylabel(f'{sensor} {what}', fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--episodes', type=int, default=4, help='per (path, density); last held out')
    ap.add_argument('--steps', type=int, default=300, help='simulator steps per episode')
    ap.add_argument('--every', type=int, default=5, help='render every N steps')
    ap.add_argument('--look-around', type=float, default=0.8, help='heading bias spread, rad')
    ap.add_argument('--restart-episodes', action='store_true',
                    help='restart an episode that ended (collision, goal) instead of walking on')
    ap.add_argument('--features', type=int, default=64, help='r, features per sensor')
    ap.add_argument('--channels', type=int, nargs='+', default=[16, 32, 32, 32])
    ap.add_argument('--epochs', type=int, default=20)
    ap.add_argument('--batch', type=int, default=64)
    ap.add_argument('--lr', type=float, default=3e-3)
    ap.add_argument('--weight-power', type=float, default=0.5,
                    help='class weights = frequency^-power (0: plain cross-entropy)')
    ap.add_argument('--threads', type=int, default=2, help='torch.set_num_threads')
    ap.add_argument('--config', type=Path, default=None, help='sensors.yaml (default config/)')
    ap.add_argument('--models-dir', type=Path, default=MODELS_DIR)
    ap.add_argument('--results', type=Path, default=REPO / 'results/encoder/pretrain.json')
    ap.add_argument('--figure', type=Path, default=REPO / 'docs/sensors/encoder_reconstruction.png',
                    help='held-out images and their reconstructions')
    args = ap.parse_args()
    if args.episodes < 2:
        ap.error('--episodes must be >= 2 (the last one of each scenario is held out)')

    th.set_num_threads(args.threads)
    cfg = SensorsConfig.load(args.config)
    t0 = time.perf_counter()
    data = collect(args, cfg)
    t_collect = time.perf_counter() - t0
    gen = th.Generator().manual_seed(args.seed)
    args.models_dir.mkdir(parents=True, exist_ok=True)
    config = {
        'args': {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        'sensors': {'camera': vars(cfg.camera), 'bev': vars(cfg.bev),
                    'prisms': vars(cfg.prisms)},
        'scenarios': {'env': 1, 'path_types': list(TRAIN_PATH_TYPES),
                      'densities': list(TRAIN_DENSITIES)},
        'torch': str(th.__version__),
    }
    header = provenance(config)
    summary = {'images': {split: len(d['fpv']) for split, d in data.items()},
               'collect_seconds': t_collect, 'sensors': {}}
    samples = {}
    for sensor in SENSORS:
        t1 = time.perf_counter()
        model, metrics = train_one(sensor, data['train'][sensor], data['heldout'][sensor],
                                   args, gen)  # fmt: skip
        metrics['train_seconds'] = time.perf_counter() - t1
        meta = {**header, 'images': summary['images'], 'metrics': metrics}
        pt = args.models_dir / f'encoder_{sensor}.pt'
        save_encoder(pt, model.encoder, meta)
        pt.with_suffix('.json').write_text(json.dumps(meta, indent=2) + '\n')
        summary['sensors'][sensor] = metrics
        held = data['heldout'][sensor]
        pick = held[np.linspace(0, len(held) - 1, 8).astype(int)]
        samples[sensor] = (pick, predict(model, pick, 8))
        print(f'{sensor}: held-out pixel accuracy {metrics["pixel_accuracy"]:.4f}, '
              f'mIoU {metrics["mean_iou"]:.4f} -> {pt}')
    reconstruction_figure(args.figure, samples)
    print(f'wrote {write_results(args.results, config, **summary)} and {args.figure}')

if __name__ == '__main__':
    main()
