"""Feature extractor FE_r (Eq. 1): shape contracts, save / reload, file checks."""

import numpy as np
import pytest
import torch as th

from hydro_msgs_py.classes import NUM_CLASSES
from hydro_nav_policy.encoder_training import SHIPPED_TRAINING, image_shapes
from hydro_nav_policy.feature_extractor import (
    EncoderSpec,
    FrozenEncoder,
    SemanticAutoencoder,
    SemanticEncoder,
    default_encoder_path,
    load_encoder,
    one_hot,
    save_encoder,
)


def labels(b, h=64, w=64, seed=0, classes=NUM_CLASSES):
    g = th.Generator().manual_seed(seed)
    return th.randint(0, classes, (b, h, w), generator=g, dtype=th.uint8)


@pytest.mark.parametrize(('h', 'w', 'r', 'channels', 'code'), [
    (64, 64, 64, (16, 32, 32, 32), 'dense'), (32, 48, 16, (8, 8), 'dense'),
    (64, 64, 1024, (16, 32), 'spatial'), (32, 48, 192, (8, 8), 'spatial')])
def test_shapes(h, w, r, channels, code):
    spec = EncoderSpec(sensor='bev', height=h, width=w, features=r, channels=channels, code=code)
    ae = SemanticAutoencoder(spec)
    x = labels(3, h, w)
    z = ae.encoder(x)
    assert z.shape == (3, r) and z.abs().max() <= 1.0
    assert ae(x).shape == (3, NUM_CLASSES, h, w)


def test_one_hot():
    x = th.tensor([[[0, 3], [NUM_CLASSES - 1, 3]]], dtype=th.uint8)
    oh = one_hot(x, NUM_CLASSES)
    assert oh.shape == (1, NUM_CLASSES, 2, 2)
    assert oh.sum(1).eq(1).all() and oh[0, 3, 0, 1] == 1 and oh[0, NUM_CLASSES - 1, 1, 0] == 1


def test_spec_validation():
    with pytest.raises(ValueError, match='sensor'):
        EncoderSpec(sensor='lidar')
    with pytest.raises(ValueError, match='divisible'):
        EncoderSpec(height=60)
    with pytest.raises(ValueError, match=r'features: expected an integer in \[1, 4096\]'):
        EncoderSpec(features=0)
    with pytest.raises(ValueError, match="code: 'sparse' is not one of"):
        EncoderSpec(code='sparse')
    with pytest.raises(ValueError, match='the 16 x 16 cells of the last conv map needs a '
                                         'multiple of 256, got 300'):
        EncoderSpec(channels=(8, 8), features=300, code='spatial')
    assert EncoderSpec(channels=(8, 8), features=512, code='spatial').code_channels == 2


def test_a_spatial_code_describes_each_cell_of_the_map_by_itself():
    """Channel-major cells of the last conv map: changing one image patch changes only the
    features of the cells that see it."""
    th.manual_seed(0)
    enc = SemanticEncoder(EncoderSpec(sensor='bev', height=32, width=32, features=2 * 64,
                                      channels=(4, 4), code='spatial')).eval()
    x = th.zeros(1, 32, 32, dtype=th.uint8)
    y = x.clone()
    y[0, 28:, 28:] = 7  # the bottom-right corner: cell (7, 7) of the 8 x 8 map and its neighbour
    with th.no_grad():
        changed = (enc(x) != enc(y)).view(2, 8, 8).any(0)
    assert changed[7, 7] and changed.sum() <= 4 and not changed[:6].any()


@pytest.mark.parametrize('code', ['dense', 'spatial'])
def test_saved_encoder_reloads_to_identical_outputs(tmp_path, code):
    th.manual_seed(1)
    enc = SemanticEncoder(EncoderSpec(sensor='fpv', features=32, code=code))
    with th.no_grad():  # non-trivial batch-norm statistics
        enc(labels(16, seed=3))
    enc.eval()
    path = tmp_path / 'enc.pt'
    save_encoder(path, enc, {'metrics': {'mean_iou': 0.5}, 'torch': th.__version__})
    loaded = load_encoder(path, 'fpv', (64, 64), 32)
    x = labels(5, seed=2)
    with th.no_grad():
        assert th.equal(enc(x), loaded(x))
    assert not loaded.training and not any(p.requires_grad for p in loaded.parameters())
    assert loaded.meta == {'metrics': {'mean_iou': 0.5}, 'torch': str(th.__version__)}


def test_load_errors_name_the_file_and_the_expectation(tmp_path):
    path = tmp_path / 'enc.pt'
    save_encoder(path, SemanticEncoder(EncoderSpec(sensor='fpv')), {})
    with pytest.raises(FileNotFoundError, match=r'missing\.pt'):
        load_encoder(tmp_path / 'missing.pt')
    with pytest.raises(ValueError, match=r'enc.pt: sensor is fpv, expected bev'):
        load_encoder(path, sensor='bev')
    msg = r'enc.pt: image \(H, W\) is \(64, 64\), expected \(32, 32\)'
    with pytest.raises(ValueError, match=msg):
        load_encoder(path, image_shape=(32, 32))
    with pytest.raises(ValueError, match=r'enc.pt: features r is 64, expected 16'):
        load_encoder(path, features=16)
    blob = th.load(path, weights_only=True)
    blob['state_dict']['fc.weight'] = th.zeros(3, 3)
    th.save(blob, path)
    with pytest.raises(ValueError, match=r'enc.pt: weight fc.weight has shape \(3, 3\)'):
        load_encoder(path)
    path.write_bytes(b'not a torch file')
    with pytest.raises(ValueError, match=r'enc\.pt: cannot be read'):
        load_encoder(path)
    th.save({'something': 1}, path)
    with pytest.raises(ValueError, match=r'not a hydro_nav_policy\.semantic_encoder/1 file'):
        load_encoder(path)


def test_shipped_encoders_match_the_sensor_config():
    """The committed encoders fit config/sensors.yaml and carry their held-out metrics."""
    from hydro_crowd_sim.core.sensors_config import SensorsConfig

    for sensor, shape in image_shapes(SensorsConfig.load()).items():
        r = SHIPPED_TRAINING[sensor].features
        enc = load_encoder(default_encoder_path(sensor), sensor, shape, r)
        assert 0.0 < enc.meta['metrics']['mean_iou'] <= 1.0
        z = enc(th.from_numpy(np.zeros((2, *shape), np.uint8)))
        assert z.shape == (2, r)


@pytest.mark.parametrize(('h', 'w', 'r', 'channels', 'code'), [
    (64, 64, 64, (16, 32, 32, 32), 'dense'), (32, 48, 16, (8, 8), 'dense'),
    (8, 16, 4, (3,), 'dense'), (64, 64, 1024, (16, 32), 'spatial'), (8, 16, 64, (3,), 'spatial')])
def test_the_frozen_encoder_computes_the_trained_one(h, w, r, channels, code):
    """Folded batch norm and the label-lookup first layer: the eval-mode function, to float
    rounding, on every class at every position (borders included) and every batch row."""
    th.manual_seed(2)
    enc = SemanticEncoder(EncoderSpec(sensor='bev', height=h, width=w, features=r,
                                      channels=channels, code=code))
    with th.no_grad():  # non-trivial batch-norm statistics and affine parameters
        for layer in enc.conv:
            if isinstance(layer, th.nn.BatchNorm2d):
                layer.weight.uniform_(0.5, 2.0)
                layer.bias.uniform_(-0.5, 0.5)
        enc(labels(16, h, w, seed=3))
    enc.eval()
    frozen = FrozenEncoder(enc)
    x = labels(6, h, w, seed=4)
    x[0] = NUM_CLASSES - 1  # a constant image: the padding rows must stay zero
    with th.no_grad():
        ref = enc(x)
    th.testing.assert_close(frozen(x), ref, rtol=0, atol=1e-5)
    th.testing.assert_close(frozen(x[2:3]), ref[2:3], rtol=0, atol=1e-5)


def test_the_frozen_shipped_encoders_compute_the_shipped_ones():
    for sensor in ('fpv', 'bev'):
        enc = load_encoder(default_encoder_path(sensor))
        # the class table it was trained on (the shipped ones predate crosswalk_closed)
        x = labels(8, enc.spec.height, enc.spec.width, seed=5, classes=enc.spec.num_classes)
        with th.no_grad():
            th.testing.assert_close(FrozenEncoder(enc)(x), enc(x), rtol=0, atol=1e-5)
