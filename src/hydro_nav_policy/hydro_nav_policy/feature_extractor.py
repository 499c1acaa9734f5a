"""The pre-trained feature extractor FE_r of Eq. 1: a small conv encoder per semantic sensor.

i^t = FE_r(g^t) + FE_r(m^t) + p^t: each sensor image (H x W class ids, one-hot to C
channels) is reduced to r features (default 64) by its own encoder, pre-trained
self-supervised as an autoencoder reconstructing the one-hot labels
(``scripts/pretrain_encoder.py``) and frozen for RL. Encoder: ``len(channels)`` 3 x 3
stride-2 convolutions with batch norm and ReLU, a linear layer to r and tanh (features in
[-1, 1]; frozen, the batch norm uses its running statistics, so every batch row is encoded
independently). Decoder (training only): the mirror image with 4 x 4 stride-2 transposed
convolutions, to per-pixel class logits.

Files: ``models/encoder_<sensor>.pt`` holds ``{'format', 'spec', 'state_dict', 'meta'}``;
``load_encoder`` checks the format, the spec (sensor, image shape, classes, r) against what
the caller expects and the weights' shapes, and names the file on any mismatch.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch as th
from torch import nn
from torch.nn import functional as F  # noqa: N812

from hydro_msgs_py.classes import NUM_CLASSES

FILE_FORMAT = 'hydro_nav_policy.semantic_encoder/1'
SENSORS: tuple[str, ...] = ('fpv', 'bev')
MODELS_DIR = Path(__file__).resolve().parent / 'models'


def default_encoder_path(sensor: str) -> Path:
    """The shipped encoder of ``sensor`` ('fpv' or 'bev')."""
    return MODELS_DIR / f'encoder_{sensor}.pt'


@dataclass(frozen=True)
class EncoderSpec:
    """Architecture of one sensor's encoder (stored in its file)."""

    sensor: str = 'fpv'
    height: int = 64  # px
    width: int = 64  # px
    num_classes: int = NUM_CLASSES
    features: int = 64  # r
    channels: tuple[int, ...] = (16, 32, 32, 32)

    def __post_init__(self) -> None:
        if self.sensor not in SENSORS:
            raise ValueError(f'EncoderSpec.sensor: {self.sensor!r} is not one of {list(SENSORS)}')
        for name, lo, hi in (('height', 8, 1024), ('width', 8, 1024), ('num_classes', 2, 256),
                             ('features', 1, 4096)):  # fmt: skip
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f'EncoderSpec.{name}: expected an integer in [{lo}, {hi}], '
                                 f'got {v!r}')  # fmt: skip
        object.__setattr__(self, 'channels', tuple(int(c) for c in self.channels))
        if not 1 <= len(self.channels) <= 6 or min(self.channels) < 1:
            raise ValueError(f'EncoderSpec.channels: 1 to 6 positive widths, got {self.channels}')
        k = 2 ** len(self.channels)
        if self.height % k or self.width % k:
            raise ValueError(f'EncoderSpec: image {self.height} x {self.width} must be divisible '
                             f'by 2^len(channels) = {k}')  # fmt: skip

    @property
    def bottleneck(self) -> tuple[int, int, int]:
        """(channels, rows, cols) of the last conv map."""
        k = 2 ** len(self.channels)
        return self.channels[-1], self.height // k, self.width // k


def one_hot(labels: th.Tensor, num_classes: int) -> th.Tensor:
    """(B, H, W) integer class ids -> (B, C, H, W) float one-hot."""
    return F.one_hot(labels.long(), num_classes).permute(0, 3, 1, 2).float()


class SemanticEncoder(nn.Module):
    """(B, H, W) class ids -> (B, r) features in [-1, 1]."""

    def __init__(self, spec: EncoderSpec) -> None:
        super().__init__()
        self.spec = spec
        self.meta: dict[str, Any] = {}  # what the file recorded (metrics, config, git rev)
        layers: list[nn.Module] = []
        c_in = spec.num_classes
        for c in spec.channels:
            layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1), nn.BatchNorm2d(c), nn.ReLU()]
            c_in = c
        self.conv = nn.Sequential(*layers)
        c, h, w = spec.bottleneck
        self.fc = nn.Linear(c * h * w, spec.features)

    def forward(self, labels: th.Tensor) -> th.Tensor:
        x = self.conv(one_hot(labels, self.spec.num_classes))
        return th.tanh(self.fc(x.flatten(1)))


class SemanticDecoder(nn.Module):
    """(B, r) features -> (B, C, H, W) class logits (training only)."""

    def __init__(self, spec: EncoderSpec) -> None:
        super().__init__()
        self.spec = spec
        c, h, w = spec.bottleneck
        self.fc = nn.Linear(spec.features, c * h * w)
        layers: list[nn.Module] = []
        widths = [*reversed(spec.channels[:-1]), spec.num_classes]
        c_in = spec.channels[-1]
        for k, c_out in enumerate(widths):
            layers.append(nn.ConvTranspose2d(c_in, c_out, 4, stride=2, padding=1))
            if k < len(widths) - 1:
                layers += [nn.BatchNorm2d(c_out), nn.ReLU()]
            c_in = c_out
        self.deconv = nn.Sequential(*layers)

    def forward(self, z: th.Tensor) -> th.Tensor:
        c, h, w = self.spec.bottleneck
        return self.deconv(F.relu(self.fc(z)).view(-1, c, h, w))


class SemanticAutoencoder(nn.Module):
    """Encoder + decoder, trained to reconstruct the one-hot labels (cross-entropy)."""

    def __init__(self, spec: EncoderSpec) -> None:
        super().__init__()
        self.encoder = SemanticEncoder(spec)
        self.decoder = SemanticDecoder(spec)

    def forward(self, labels: th.Tensor) -> th.Tensor:
        return self.decoder(self.encoder(labels))


def save_encoder(path: str | Path, encoder: SemanticEncoder, meta: dict[str, Any]) -> None:
    """Write the encoder's spec, weights and ``meta`` (JSON-like: metrics, config, git rev)."""
    spec = dataclasses.asdict(encoder.spec)
    spec['channels'] = list(spec['channels'])
    meta = json.loads(json.dumps(meta))  # plain types only: the file loads with weights_only
    th.save({'format': FILE_FORMAT, 'spec': spec, 'meta': meta,
             'state_dict': {k: v.detach().cpu().clone() for k, v in
                            encoder.state_dict().items()}}, Path(path))  # fmt: skip


def load_encoder(
    path: str | Path,
    sensor: str | None = None,
    image_shape: tuple[int, int] | None = None,
    features: int | None = None,
) -> SemanticEncoder:
    """A frozen encoder (eval mode, no grad) from ``path``; the optional expectations
    (sensor, (H, W), r) and the weights' shapes are checked, errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'encoder file {path} not found (run scripts/pretrain_encoder.py)')
    try:
        blob = th.load(path, map_location='cpu', weights_only=True)
    except Exception as exc:
        raise ValueError(f'encoder file {path}: cannot be read as a torch file ({exc})') from None
    if not isinstance(blob, dict) or blob.get('format') != FILE_FORMAT:
        raise ValueError(f'encoder file {path}: not a {FILE_FORMAT} file')
    try:
        spec = EncoderSpec(**blob['spec'])
    except (TypeError, ValueError) as exc:
        raise ValueError(f'encoder file {path}: bad spec ({exc})') from None
    expected = {'sensor': sensor, 'image (H, W)': image_shape, 'features r': features}
    actual = {'sensor': spec.sensor, 'image (H, W)': (spec.height, spec.width),
              'features r': spec.features}  # fmt: skip
    for key, want in expected.items():
        if want is None:
            continue
        want = tuple(want) if key == 'image (H, W)' else want
        if want != actual[key]:
            raise ValueError(f'encoder file {path}: {key} is {actual[key]}, expected {want}')
    encoder = SemanticEncoder(spec)
    state = blob['state_dict']
    own = encoder.state_dict()
    if set(state) != set(own):
        raise ValueError(f'encoder file {path}: weights {sorted(state)} do not match the '
                         f'architecture {sorted(own)}')  # fmt: skip
    for k, v in own.items():
        if tuple(state[k].shape) != tuple(v.shape):
            raise ValueError(f'encoder file {path}: weight {k} has shape '
                             f'{tuple(state[k].shape)}, expected {tuple(v.shape)}')  # fmt: skip
    encoder.load_state_dict(state)
    encoder.eval()
    encoder.requires_grad_(False)
    encoder.meta = blob.get('meta', {})
    return encoder
