"""Pre-training of the feature extractor FE_r (Eq. 1): one autoencoder per semantic sensor.

Images are collected by stepping the Simulator over the training scenarios (Environment 1,
the five path types, the training densities): ``episodes`` episodes per (path, density)
walk the agent along its route with a seeded heading bias
(``hydro_crowd_sim.core.route_walk``) and render both sensors every ``every`` steps. The
last episode of each (path, density) is held out. Each autoencoder (its architecture,
epochs and class balance per sensor: ``SensorTraining``) is trained with class-weighted
cross-entropy on the one-hot labels (weights frequency^-power, so that small classes
count), then pixel accuracy and mean IoU (over the classes present in the held-out
labels or predictions) are measured on the held-out images. The same seed gives the same
data and, on the same torch build and thread count, the same weights.
``scripts/pretrain_encoder.py`` is the command line.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch as th
from matplotlib.figure import Figure
from torch.nn import functional as F  # noqa: N812
from tqdm import tqdm

from hydro_crowd_sim.core.route_walk import walk_episode
from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_msgs_py.classes import CLASS_NAME, NUM_CLASSES, colorize
from hydro_nav_policy.feature_extractor import (
    CODES,
    SENSORS,
    EncoderSpec,
    SemanticAutoencoder,
)
from hydro_nav_policy.splits import PATHS, TRAIN_DENSITIES


@dataclass(frozen=True)
class SensorTraining:
    """One sensor's encoder architecture (``EncoderSpec``'s r, channels, code) and how long and
    how class-balanced its autoencoder is trained."""

    sensor: str
    features: int  # r
    channels: tuple[int, ...]
    code: str  # 'dense' or 'spatial' (feature_extractor)
    weight_power: float  # class weights = frequency^-power (0: plain cross-entropy)
    epochs: int

    def __post_init__(self) -> None:
        object.__setattr__(self, 'channels', tuple(int(c) for c in self.channels))
        where = f'PretrainConfig.{self.sensor}'
        if self.sensor not in SENSORS:
            raise ValueError(f'{where}: sensor is not one of {list(SENSORS)}')
        if self.code not in CODES:
            raise ValueError(f'{where}.code: {self.code!r} is not one of {list(CODES)}')
        if self.epochs < 1:
            raise ValueError(f'{where}.epochs: must be >= 1, got {self.epochs!r}')
        if not self.weight_power >= 0.0:
            raise ValueError(f'{where}.weight_power: must be >= 0, got {self.weight_power!r}')

    def spec(self, height: int, width: int) -> EncoderSpec:
        """The encoder's spec for images of ``height`` x ``width``."""
        return EncoderSpec(sensor=self.sensor, height=height, width=width,
                           features=self.features, channels=self.channels, code=self.code)


#: the shipped encoders' settings (``results/encoder/pretrain.json`` measures them): spatial
#: codes of 4 values per cell, the FPV's over 8 x 8 cells of its image, the BEV's over
#: 16 x 16 cells of 0.5 m, so that a pedestrian's 4 x 4 px survive it (the FPV's earlier
#: dense code, ``encoder_fpv_dense_r256.pt``, stopped short of 0.6 obstacle IoU)
SHIPPED_TRAINING: dict[str, SensorTraining] = {
    'fpv': SensorTraining('fpv', 256, (16, 32, 64), 'spatial', 1.0, 60),
    'bev': SensorTraining('bev', 1024, (32, 64), 'spatial', 0.5, 30),
}


@dataclass(frozen=True)
class PretrainConfig:
    """What the images and the training are made of (the command line's options)."""

    seed: int = 0
    episodes: int = 4  # per (path, density); the last one held out
    steps: int = 300  # simulator steps per episode
    every: int = 5  # render every N steps
    look_around: float = 0.8  # heading bias spread, rad
    restart_episodes: bool = False  # restart an ended episode instead of walking on
    batch: int = 64
    lr: float = 3e-3
    fpv: SensorTraining = SHIPPED_TRAINING['fpv']
    bev: SensorTraining = SHIPPED_TRAINING['bev']

    def __post_init__(self) -> None:
        for name, lo in (('episodes', 2), ('steps', 1), ('every', 1), ('batch', 1)):
            if getattr(self, name) < lo:
                raise ValueError(f'PretrainConfig.{name}: must be >= {lo}, got '
                                 f'{getattr(self, name)!r}'
                                 + (' (the last episode of each scenario is held out)'
                                    if name == 'episodes' else ''))
        if not self.look_around >= 0.0:
            raise ValueError(f'PretrainConfig.look_around: must be >= 0, got '
                             f'{self.look_around!r}')
        if not self.lr > 0.0:
            raise ValueError(f'PretrainConfig.lr: must be > 0, got {self.lr!r}')
        for sensor in SENSORS:
            if getattr(self, sensor).sensor != sensor:
                raise ValueError(f'PretrainConfig.{sensor}: holds the '
                                 f'{getattr(self, sensor).sensor} settings')


Images = dict[str, dict[str, np.ndarray]]


def image_shapes(sensors: SensorsConfig) -> dict[str, tuple[int, int]]:
    """(H, W) of each sensor's images under ``sensors``."""
    return {'fpv': (sensors.camera.height, sensors.camera.width),
            'bev': (sensors.bev.height, sensors.bev.width)}


def collect(cfg: PretrainConfig, sensors: SensorsConfig, progress: bool = True) -> Images:
    """{'train' | 'heldout': {'fpv': (N, H, W), 'bev': (N, H, W)}} uint8 class ids."""
    data: dict[str, dict[str, list[np.ndarray]]] = {
        split: {s: [] for s in SENSORS} for split in ('train', 'heldout')}
    combos = [(p, d) for p in PATHS for d in TRAIN_DENSITIES]
    bar = tqdm(total=len(combos) * cfg.episodes, desc='collect', unit='episode',
               disable=not progress)
    for ci, (path_type, density) in enumerate(combos):
        sc = build_scenario(1, path_type)
        cameras = SemanticSensors(sc, sensors)
        sim = Simulator(sc, SimConfig(density=density))
        for ep in range(cfg.episodes):
            split = 'heldout' if ep == cfg.episodes - 1 else 'train'
            seed = cfg.seed * 100_000 + ci * 100 + ep
            for s in walk_episode(sim, seed, cfg.steps, cfg.every, cfg.look_around,
                                  restart_on_end=cfg.restart_episodes):
                fpv, bev = cameras.render(s.agent.data, s.crowd, s.obstacles, s.t)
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
    """The decoded class ids of ``images`` (eval mode, batches of ``batch``)."""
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


def train_one(sensor: str, train: np.ndarray, heldout: np.ndarray, cfg: PretrainConfig,
              gen: th.Generator, progress: bool = True) -> tuple[SemanticAutoencoder, dict]:
    """Train ``sensor``'s autoencoder on ``train``; its held-out metrics and last loss."""
    settings: SensorTraining = getattr(cfg, sensor)
    spec = settings.spec(*train.shape[1:])
    with th.random.fork_rng(devices=[]):  # seeded initial weights; torch's own RNG left as is
        th.manual_seed(int(th.randint(0, 2**31 - 1, (1,), generator=gen)))
        model = SemanticAutoencoder(spec)
    opt = th.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=1e-4)
    steps_per_epoch = int(np.ceil(len(train) / cfg.batch))
    sched = th.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr,
                                             total_steps=settings.epochs * steps_per_epoch)
    weights = class_weights(train, settings.weight_power)
    data = th.from_numpy(train)
    bar = tqdm(total=settings.epochs * steps_per_epoch, desc=f'train {sensor}', unit='batch',
               disable=not progress)
    total = 0.0
    for epoch in range(settings.epochs):
        order = th.randperm(len(train), generator=gen)
        total = 0.0
        for k in range(steps_per_epoch):
            x = data[order[k * cfg.batch : (k + 1) * cfg.batch]]
            loss = F.cross_entropy(model(x), x.long(), weight=weights)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach())
            bar.update()
        bar.set_postfix(epoch=epoch + 1, loss=f'{total / steps_per_epoch:.4f}')
    bar.close()
    metrics = segmentation_metrics(predict(model, heldout, 256), heldout)
    metrics['train_pixel_accuracy'] = segmentation_metrics(
        predict(model, train[:1000], 256), train[:1000])['pixel_accuracy']  # fmt: skip
    metrics['final_train_loss'] = total / steps_per_epoch
    return model, metrics


@dataclass
class Trained:
    """One sensor's trained autoencoder, its metrics and held-out samples with their
    reconstructions (for ``reconstruction_figure``)."""

    sensor: str
    model: SemanticAutoencoder
    metrics: dict
    samples: tuple[np.ndarray, np.ndarray] = field(repr=False)


def train_all(data: Images, cfg: PretrainConfig, progress: bool = True) -> Iterator[Trained]:
    """Train each sensor's autoencoder in turn (one seeded generator for all); each one's
    ``metrics`` include its ``train_seconds``."""
    gen = th.Generator().manual_seed(cfg.seed)
    for sensor in SENSORS:
        start = time.perf_counter()
        model, metrics = train_one(sensor, data['train'][sensor], data['heldout'][sensor],
                                   cfg, gen, progress)  # fmt: skip
        metrics['train_seconds'] = time.perf_counter() - start
        held = data['heldout'][sensor]
        pick = held[np.linspace(0, len(held) - 1, 8).astype(int)]
        yield Trained(sensor, model, metrics, (pick, predict(model, pick, 8)))


def reconstruction_figure(path: Path, samples: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """PNG: per sensor, held-out images (top) above their reconstructions (bottom)."""
    n = max(len(v[0]) for v in samples.values())
    fig = Figure(figsize=(1.6 * n, 3.4 * len(samples)))
    axes = fig.subplots(2 * len(samples), n, squeeze=False)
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
