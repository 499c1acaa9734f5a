"""First-person semantic camera against hand-placed scenes (pinhole model computed by hand).

Default test camera: 64 x 64, hfov 90 deg -> f = 32 px, eye 1.5 m, pitch 0 -> horizon at
row 32. A point at forward depth X, left offset Y, height z lands on column 32 - 32 Y / X
and row 32 - 32 (z - 1.5) / X; pixel (i, j) is covered when its centre (j + .5, i + .5) is.
"""

import dataclasses
import math

import numpy as np
import pytest

from hydro_crowd_sim.core.camera import SemanticCamera, scene_boxes, static_prisms
from hydro_crowd_sim.core.sensors_config import CameraConfig, PrismHeights, SensorsConfig
from hydro_crowd_sim.core.state import CrowdData, DynamicObstacles
from hydro_crowd_sim.core.world import LabelMap
from hydro_msgs_py.classes import CLASS_ID

SKY, SIDEWALK, ROAD = CLASS_ID['sky'], CLASS_ID['sidewalk'], CLASS_ID['road']
PED, VEH, BUILDING = CLASS_ID['pedestrian'], CLASS_ID['vehicle'], CLASS_ID['building']
UNKNOWN = CLASS_ID['unknown']
CAM = CameraConfig(width=64, height=64, hfov_deg=90.0, eye_height=1.5, pitch_deg=0.0,
                   max_range=30.0, near=0.05)
RES = 0.05


def flat_map(fill=SIDEWALK, size=40.0):
    """A size x size m map centred on the origin, all ``fill``."""
    n = round(size / RES)
    labels = np.full((n, n), fill, np.uint8)
    return LabelMap(labels, np.array([-size / 2, -size / 2]), RES)


def box(x, y, hx, hy, h, cls, yaw=0.0):
    return [x, y, yaw, hx, hy, h, cls]


def render(boxes=(), lm=None, pose=(0.0, 0.0, 0.0), cam=CAM, prisms=None):
    lm = lm if lm is not None else flat_map()
    prisms = prisms or static_prisms(lm, PrismHeights())
    b = np.array(boxes, dtype=np.float64).reshape(-1, 7)
    return SemanticCamera(cam).render(np.array(pose), lm, prisms, b)


def covered(lo, hi):
    """Indices of the pixels whose centres lie in [lo, hi)."""
    return list(range(math.ceil(lo - 0.5), math.ceil(hi - 0.5)))


def test_empty_scene_sky_above_horizon_ground_below():
    img = render()
    assert img.shape == (64, 64) and img.dtype == np.uint8
    assert (img[:32] == SKY).all()
    # ground row r is at forward depth X = 48 / (r + 0.5 - 32): rows 32, 33 lie beyond 30 m
    assert (img[32:34] == UNKNOWN).all()
    assert (img[34:] == SIDEWALK).all()


def test_box_straight_ahead_lands_on_the_hand_computed_pixels():
    # near face at X = 4.5, Y in [-0.5, 0.5], z in [0, 2]
    img = render([box(5.0, 0.0, 0.5, 0.5, 2.0, PED)])
    cols = covered(32 - 32 * 0.5 / 4.5, 32 + 32 * 0.5 / 4.5)
    rows = covered(32 - 32 * 0.5 / 4.5, 32 + 32 * 1.5 / 4.5)
    assert cols == list(range(28, 36)) and rows == list(range(28, 43))
    mask = img == PED
    expected = np.zeros_like(mask)
    expected[np.ix_(rows, cols)] = True
    np.testing.assert_array_equal(mask, expected)
    assert img[27, 31] == SKY and img[43, 31] == SIDEWALK


def test_box_to_the_left_appears_on_the_image_left_and_yaw_rotates_the_view():
    img = render([box(5.0, 2.0, 0.3, 0.3, 1.8, PED)])
    cols = np.nonzero((img == PED).any(0))[0]
    # centre Y = 2 at X = 5: column 32 - 32 * 2 / 5 = 19.2
    assert cols.max() < 32 and cols.min() <= 19 <= cols.max()
    # the same scene seen from a camera rotated by 90 deg, box rotated with it
    rot = render([box(-2.0, 5.0, 0.3, 0.3, 1.8, PED, yaw=math.pi / 2)],
                 pose=(0.0, 0.0, math.pi / 2))
    np.testing.assert_array_equal(rot, img)


def test_roof_of_a_box_lower_than_the_eye_is_seen():
    # height 1 < eye 1.5: the roof spans from the far top edge (X = 5.5) to the near one
    img = render([box(5.0, 0.0, 0.5, 0.5, 1.0, VEH)])
    top = 32 + 32 * 0.5 / 5.5  # far top edge, 34.9: row 35 is roof (face starts at 35.6)
    assert img[math.ceil(top - 0.5), 32] == VEH
    assert img[math.ceil(top - 0.5) - 1, 32] == SIDEWALK


def test_nearer_box_occludes_a_farther_one():
    near = box(4.0, 0.0, 0.25, 0.25, 1.7, PED)
    far = box(8.0, 0.0, 0.5, 2.0, 1.5, VEH)
    for order in ([near, far], [far, near]):
        img = render(order)
        assert img[38, 32] == PED  # centre column: the pedestrian in front
        # X = 7.5, Y = 1.5: column 32 - 6.4 = 25.6 is the car, beside the pedestrian
        assert img[36, 27] == VEH
        assert (img == PED).sum() == (render([near]) == PED).sum()


def test_ground_classes_and_max_range():
    lm = flat_map()
    labels = lm.labels.copy()
    labels[:, round((10.0 + 20.0) / RES):] = ROAD  # road for x >= 10 m
    lm = LabelMap(labels, lm.origin, RES)
    img = render(lm=lm)
    # ground row r: X = 32 * 1.5 / (r + 0.5 - 32); row 36 -> 10.7 m (road), 37 -> 8.7 m
    assert img[36, 32] == ROAD and img[37, 32] == SIDEWALK
    short = dataclasses.replace(CAM, max_range=20.0)
    img = render(lm=lm, cam=short)
    assert img[33, 32] == UNKNOWN  # X = 32 m
    assert img[34, 32] == ROAD  # X = 19.2 m


def test_pitch_moves_the_horizon_up():
    cam = dataclasses.replace(CAM, pitch_deg=10.0)
    r_h = 32 - 32 * math.tan(math.radians(10.0))  # 26.36
    img = render(cam=cam)
    assert cam.horizon_row == pytest.approx(r_h)
    assert (img[:26] == SKY).all() and not (img[26:] == SKY).any()
    # the bottom row's ground at X = 48 / (63.5 - 26.36) = 1.29 m
    assert img[63, 32] == SIDEWALK


def test_extruded_building_from_the_label_map():
    lm = flat_map()
    labels = lm.labels.copy()
    labels[:, round(30.0 / RES):round(32.0 / RES)] = BUILDING  # x in [10, 12]
    lm = LabelMap(labels, lm.origin, RES)
    prisms = static_prisms(lm, PrismHeights(building_height=8.0))
    assert prisms.group_class.tolist() == [BUILDING]
    img = render(lm=lm, prisms=prisms)
    x = 10.0 + RES / 2  # contours run through the border cells' centres
    rows = covered(32 - 32 * 6.5 / x, 32 + 32 * 1.5 / x)
    assert (img[rows, 32] == BUILDING).all()
    assert img[rows[0] - 1, 32] == SKY and img[rows[-1] + 1, 32] == SIDEWALK
    # standing inside the building: everything is building
    inside = render(lm=lm, prisms=prisms, pose=(11.0, 0.0, 0.0))
    assert (inside == BUILDING).all()


def test_box_behind_or_beyond_range_is_not_drawn():
    img = render([box(-3.0, 0.0, 0.5, 0.5, 2.0, PED), box(40.0, 0.0, 2.0, 2.0, 3.0, VEH)])
    assert not np.isin(img, [PED, VEH]).any()


def test_scene_boxes_keeps_active_pedestrians_and_obstacles():
    crowd = CrowdData.empty(3)
    crowd.position[:] = [[1, 0], [2, 0], [3, 0]]
    crowd.box[:] = [0.3, 0.5, 1.7]
    crowd.active[:] = [True, False, True]
    obs = DynamicObstacles.empty(1)
    obs.center[0] = [5, 5]
    obs.half_extent[0] = [2.0, 0.8]
    obs.height[0] = 1.5
    obs.semantic[0] = VEH
    obs.active[0] = True
    rows = scene_boxes(crowd, obs)
    np.testing.assert_allclose(rows, [[1, 0, 0, 0.15, 0.25, 1.7, PED],
                                      [3, 0, 0, 0.15, 0.25, 1.7, PED],
                                      [5, 5, 0, 2.0, 0.8, 1.5, VEH]])
    assert scene_boxes(None, None).shape == (0, 7)


def test_config_errors_name_the_key_and_range(tmp_path):
    with pytest.raises(ValueError, match=r'camera\.hfov_deg.*\[10.0, 170.0\]'):
        CameraConfig(hfov_deg=200.0)
    with pytest.raises(ValueError, match=r'camera\.width: expected an integer'):
        CameraConfig(width=64.5)
    cfg = SensorsConfig.load()
    assert cfg.camera.width == 64 and cfg.bev.resolution == 0.125
    bad = tmp_path / 'sensors.yaml'
    text = (SensorsConfig.load.__globals__['config_dir']() / 'sensors.yaml').read_text()
    bad.write_text(text.replace('eye_height: 1.5', 'eye_height: 7.0'))
    with pytest.raises(ValueError, match=r'sensors.yaml: camera.eye_height: 7.0 is outside'):
        SensorsConfig.load(bad)
