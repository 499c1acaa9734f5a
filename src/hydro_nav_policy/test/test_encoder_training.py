"""hydro_nav_policy.encoder_training: class weights, segmentation metrics, a seeded training
run on synthetic label maps, and the configuration's checks."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from hydro_msgs_py.classes import CLASS_NAME, NUM_CLASSES
from hydro_nav_policy.encoder_training import (
    PretrainConfig,
    SensorTraining,
    class_weights,
    segmentation_metrics,
    train_all,
    train_one,
)


def test_class_weights_have_a_pixel_weighted_mean_of_one_and_zero_for_absent_classes():
    labels = np.array([0] * 90 + [1] * 10, dtype=np.uint8)
    w = class_weights(labels, 0.5).numpy()
    freq = np.bincount(labels, minlength=NUM_CLASSES) / labels.size
    assert float((w * freq).sum()) == pytest.approx(1.0)
    assert w[1] / w[0] == pytest.approx(3.0)  # (0.1 / 0.9)^-0.5
    assert not w[2:].any()
    assert class_weights(labels, 0.0).numpy()[:2] == pytest.approx([1.0, 1.0])


def test_segmentation_metrics_count_the_classes_present_in_either():
    truth = np.array([[0, 0, 1, 1]])
    pred = np.array([[0, 1, 1, 2]])
    m = segmentation_metrics(pred, truth)
    assert m['pixel_accuracy'] == 0.5
    assert m['iou'] == {CLASS_NAME[0]: 0.5, CLASS_NAME[1]: pytest.approx(1 / 3),
                        CLASS_NAME[2]: 0.0}
    assert m['mean_iou'] == pytest.approx((0.5 + 1 / 3) / 3)


def synthetic(n: int, seed: int) -> np.ndarray:
    """Label maps of two classes: a square of class 1 at a random place on class 0."""
    rng = np.random.default_rng(seed)
    out = np.zeros((n, 16, 16), np.uint8)
    for img, (r, c) in zip(out, rng.integers(0, 10, size=(n, 2))):
        img[r:r + 6, c:c + 6] = 1
    return out


def small(features: int, channels: tuple[int, ...], epochs: int, code: str = 'dense',
          **kw) -> PretrainConfig:
    """A config training both sensors' autoencoders alike (tiny images, few epochs)."""
    return PretrainConfig(**kw, **{s: SensorTraining(s, features, channels, code, 0.5, epochs)
                                   for s in ('fpv', 'bev')})


CFG = small(8, (8, 8), 20, batch=8, lr=1e-2)


def test_a_seeded_training_run_learns_and_repeats_itself():
    train, held = synthetic(32, 0), synthetic(8, 1)
    runs = [train_one('fpv', train, held, CFG, th.Generator().manual_seed(5), progress=False)
            for _ in range(2)]
    (model, metrics), (_, again) = runs
    assert model.encoder.spec.height == 16 and model.encoder.spec.features == 8
    assert metrics == again  # same seed, same data: the same run
    assert metrics['pixel_accuracy'] > float((held == 0).mean())  # more than the majority class
    assert set(metrics) >= {'pixel_accuracy', 'mean_iou', 'train_pixel_accuracy',
                            'final_train_loss'}


def test_train_all_trains_each_sensor_and_keeps_held_out_samples():
    data = {'train': {'fpv': synthetic(16, 0), 'bev': synthetic(16, 2)},
            'heldout': {'fpv': synthetic(8, 1), 'bev': synthetic(8, 3)}}
    trained = list(train_all(data, small(4, (4,), 1, batch=8), progress=False))
    assert [t.sensor for t in trained] == ['fpv', 'bev']
    for t in trained:
        truth, pred = t.samples
        assert truth.shape == pred.shape == (8, 16, 16) and t.metrics['train_seconds'] >= 0


@pytest.mark.parametrize(('key', 'value', 'message'), [
    ('episodes', 1, r'PretrainConfig.episodes: must be >= 2, got 1 \(the last episode'),
    ('every', 0, 'PretrainConfig.every: must be >= 1, got 0'),
    ('lr', 0.0, 'PretrainConfig.lr: must be > 0, got 0.0'),
    ('bev', SensorTraining('fpv', 4, (4,), 'dense', 0.5, 1),
     'PretrainConfig.bev: holds the fpv settings'),
])
def test_the_configuration_names_a_bad_key(key, value, message):
    with pytest.raises(ValueError, match=message):
        PretrainConfig(**{key: value})


@pytest.mark.parametrize(('key', 'value', 'message'), [
    ('weight_power', -1.0, 'PretrainConfig.bev.weight_power: must be >= 0, got -1.0'),
    ('epochs', 0, 'PretrainConfig.bev.epochs: must be >= 1, got 0'),
    ('code', 'sparse', "PretrainConfig.bev.code: 'sparse' is not one of"),
])
def test_a_sensors_settings_name_a_bad_key(key, value, message):
    good = dict(sensor='bev', features=4, channels=(4,), code='dense', weight_power=0.5, epochs=1)
    with pytest.raises(ValueError, match=message):
        SensorTraining(**{**good, key: value})


def test_a_spatial_code_trains_and_keeps_one_value_per_cell():
    train, held = synthetic(16, 0), synthetic(8, 1)
    model, _ = train_one('bev', train, held, small(2 * 16, (4, 4), 1, 'spatial', batch=8),
                         th.Generator().manual_seed(0), progress=False)
    assert model.encoder.spec.code == 'spatial' and model.encoder.spec.code_channels == 2
    assert model.encoder(th.from_numpy(held)).shape == (8, 32)  # 2 x the 4 x 4 cells


def test_training_leaves_torchs_global_random_state_alone():
    before = th.random.get_rng_state()
    train_one('bev', synthetic(8, 0), synthetic(8, 1), small(4, (4,), 1, batch=8),
              th.Generator().manual_seed(1), progress=False)
    assert th.equal(th.random.get_rng_state(), before)
