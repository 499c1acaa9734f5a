"""The pre-trained feature extractor FE_r of Eq. 1: a small conv encoder per semantic sensor.

i^t = FE_r(g^t) + FE_r(m^t) + p^t: each sensor image (H x W class ids, one-hot to C
channels) is reduced to r features by its own encoder, pre-trained self-supervised as an
autoencoder reconstructing the one-hot labels (``scripts/pretrain_encoder.py``) and frozen
for RL. Encoder: ``len(channels)`` 3 x 3 stride-2 convolutions with batch norm and ReLU,
then the code, squashed by tanh (features in [-1, 1]; frozen, the batch norm uses its
running statistics, so every batch row is encoded independently):

- ``code='dense'``: a linear layer from the last conv map to r;
- ``code='spatial'``: a 1 x 1 convolution to r / (rows x cols) channels at every cell of
  the last conv map, flattened (channel-major). Each cell describes its own patch of the
  image, so small objects (a pedestrian is 4 x 4 px of the BEV) survive the code.

Decoder (training only): the code's inverse (a linear layer, or a 1 x 1 convolution with
batch norm and ReLU), then the mirror image of the encoder with 4 x 4 stride-2 transposed
convolutions, to per-pixel class logits.

Files: ``models/encoder_<sensor>.pt`` (the shipped defaults; ``encoder_<sensor>_12class_r64.pt``
are the older dense r = 64 encoders of the 12-class table, which earlier policies link to)
hold ``{'format', 'spec', 'state_dict', 'meta'}``; ``load_encoder`` checks the format, the
spec (sensor, image shape, classes, r) against what the caller expects and the weights'
shapes, and names the file on any mismatch.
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
CODES: tuple[str, ...] = ('dense', 'spatial')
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
    code: str = 'dense'  # 'dense' (linear layer) or 'spatial' (1 x 1 conv; module docstring)

    def __post_init__(self) -> None:
        if self.sensor not in SENSORS:
            raise ValueError(f'EncoderSpec.sensor: {self.sensor!r} is not one of {list(SENSORS)}')
        if self.code not in CODES:
            raise ValueError(f'EncoderSpec.code: {self.code!r} is not one of {list(CODES)}')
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
        cells = (self.height // k) * (self.width // k)
        if self.code == 'spatial' and self.features % cells:
            raise ValueError(f'EncoderSpec.features: a spatial code over the {self.height // k} x '
                             f'{self.width // k} cells of the last conv map needs a multiple of '
                             f'{cells}, got {self.features}')  # fmt: skip

    @property
    def bottleneck(self) -> tuple[int, int, int]:
        """(channels, rows, cols) of the last conv map."""
        k = 2 ** len(self.channels)
        return self.channels[-1], self.height // k, self.width // k

    @property
    def code_channels(self) -> int:
        """Channels per cell of a spatial code (r / (rows x cols))."""
        _, h, w = self.bottleneck
        return self.features // (h * w)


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
        self.fc = code_layer(spec)

    def forward(self, labels: th.Tensor) -> th.Tensor:
        return encode(self.fc, self.conv(one_hot(labels, self.spec.num_classes)))


def code_layer(spec: EncoderSpec) -> nn.Linear | nn.Conv2d:
    """The layer from the last conv map to the code: dense or spatial (module docstring)."""
    c, h, w = spec.bottleneck
    if spec.code == 'spatial':
        return nn.Conv2d(c, spec.code_channels, 1)
    return nn.Linear(c * h * w, spec.features)


def encode(fc: nn.Linear | nn.Conv2d, x: th.Tensor) -> th.Tensor:
    """(B, c, h, w) last conv map -> (B, r) features in [-1, 1] through the code layer."""
    if isinstance(fc, nn.Conv2d):
        return th.tanh(fc(x)).flatten(1)
    return th.tanh(fc(x.flatten(1)))


def fold_batch_norm(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> tuple[th.Tensor, th.Tensor]:
    """The weight and bias of ``bn(conv(x))`` as one convolution (eval-mode statistics):
    W' = W g / sqrt(var + eps), b' = (b - mean) g / sqrt(var + eps) + beta."""
    scale = bn.weight / th.sqrt(bn.running_var + bn.eps)
    bias = conv.bias if conv.bias is not None else th.zeros_like(bn.running_mean)
    return ((conv.weight * scale[:, None, None, None]).contiguous(),
            ((bias - bn.running_mean) * scale + bn.bias).contiguous())


class FrozenEncoder(nn.Module):
    """Inference-only form of a frozen ``SemanticEncoder``: the same function (to float
    rounding) in fewer, cheaper operations, for the policy node's per-decision latency.

    - Batch norm is folded into each convolution (``fold_batch_norm``).
    - The first convolution reads the label map instead of its one-hot: on a one-hot input,
      output pixel (i, j) is the bias plus, for each kernel tap t, the weight column of the
      class under that tap, i.e. one ``embedding_bag`` (sum) over a table of (tap, class)
      rows. A tap in the zero padding reads C extra zero rows (whatever the class under
      it); the bias is added to the rows of the centre tap, which never falls in the
      padding.

    Labels must be valid class ids (``build_observation`` validates them); an id >= C would
    read another tap's row instead of failing.
    """

    def __init__(self, encoder: SemanticEncoder) -> None:
        super().__init__()
        self.spec, self.meta = encoder.spec, encoder.meta
        layers = list(encoder.conv)
        pairs = [(layers[k], layers[k + 1]) for k in range(0, len(layers), 3)]
        first = pairs[0][0]
        (kh, kw), (sh, sw), (ph, pw) = first.kernel_size, first.stride, first.padding
        if ph >= kh or pw >= kw:
            raise ValueError(f'FrozenEncoder: padding {first.padding} leaves no tap that is '
                             f'always inside a {kh} x {kw} kernel')
        height, width, classes = self.spec.height, self.spec.width, self.spec.num_classes
        weight, bias = fold_batch_norm(*pairs[0])
        table = weight.permute(2, 3, 1, 0).clone()  # (kh, kw, C, out): row (tap, class)
        table[ph, pw] += bias  # the centre tap: at (i sh, j sw), inside the image
        table = table.reshape(kh * kw * classes, -1)
        self.table = th.cat([table, th.zeros(classes, table.shape[1])])  # + padding rows
        self.out_shape = ((height + 2 * ph - kh) // sh + 1, (width + 2 * pw - kw) // sw + 1)
        rows = th.arange(self.out_shape[0])[:, None, None, None] * sh + th.arange(kh)[:, None] - ph
        cols = th.arange(self.out_shape[1])[None, :, None, None] * sw + th.arange(kw) - pw
        inside = ((rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)).reshape(
            -1, kh * kw)
        # (h' w', taps): the pixel under each tap of each output pixel (clamped into the
        # image), and the table row of class 0 there: the tap's, or the padding rows
        self.taps = (rows.clamp(0, height - 1) * width + cols.clamp(0, width - 1)).reshape(
            -1, kh * kw)
        self.tap_rows = th.where(inside, th.arange(kh * kw) * classes, kh * kw * classes)
        # the bags of one image as flat offsets (a 2-D input makes embedding_bag build them)
        self.offsets = th.arange(0, self.taps.numel(), kh * kw)
        self.convs = [(*fold_batch_norm(conv, bn), conv.stride, conv.padding)
                      for conv, bn in pairs[1:]]
        self.fc = encoder.fc

    def forward(self, labels: th.Tensor) -> th.Tensor:
        """(B, H, W) class ids -> (B, r), as ``SemanticEncoder.forward`` in eval mode."""
        b = labels.shape[0]
        taps = self.taps if b == 1 else (  # flat positions in the whole batch
            self.taps + labels[0].numel() * th.arange(b).view(-1, 1, 1))
        index = th.take(labels, taps) + self.tap_rows  # (B h' w', taps) table rows
        offsets = self.offsets if b == 1 else th.arange(0, index.numel(), self.taps.shape[1])
        x = F.embedding_bag(index.view(-1), self.table, offsets, mode='sum').relu_()
        x = x.view(b, *self.out_shape, -1).permute(0, 3, 1, 2)
        for weight, bias, stride, padding in self.convs:
            x = F.conv2d(x, weight, bias, stride, padding).relu_()
        return encode(self.fc, x)


class SemanticDecoder(nn.Module):
    """(B, r) features -> (B, C, H, W) class logits (training only)."""

    def __init__(self, spec: EncoderSpec) -> None:
        super().__init__()
        self.spec = spec
        c, h, w = spec.bottleneck
        if spec.code == 'spatial':  # the code's cells back to the last conv map's channels
            self.fc: nn.Module = nn.Sequential(
                nn.Unflatten(1, (spec.code_channels, h, w)), nn.Conv2d(spec.code_channels, c, 1),
                nn.BatchNorm2d(c))
        else:
            self.fc = nn.Sequential(nn.Linear(spec.features, c * h * w), nn.Unflatten(1, (c, h, w)))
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
        return self.deconv(F.relu(self.fc(z)))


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
