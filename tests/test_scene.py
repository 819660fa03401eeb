"""The authors' scene, rendered for real by pybullet with qibullet's Pepper."""

import numpy as np
import pytest

from bodyimage_lite.config import ARM
from bodyimage_lite.scene import PepperScene

ARM_LINK_PREFIXES = ("RShoulder", "RBicep", "RElbow", "RForeArm", "r_wrist", "RHand", "RFinger", "RThumb")


def test_render_shapes_and_mask(scene):
    rgb, mask = scene.render([0.0, -0.5, 0.5, 0.0])
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert mask.shape == (240, 320) and mask.dtype == bool


def test_arm_visible_often_and_only_the_arm_ever(scene):
    rng = np.random.default_rng(123)
    visible, seen = 0, set()
    n = 60
    for m in ARM.sample(rng, n):
        scene.set_posture(m)
        _rgb, seg = scene.render_segmented()
        # Every pixel is either the green wall or Pepper: no floor, no sky.
        objects = set(np.unique(seg & ((1 << 24) - 1)).tolist())
        assert objects <= {scene.wall_id, scene.robot_id}
        links = scene.visible_links(seg)
        seen |= links
        visible += bool(links)
    assert visible / n >= 0.6
    assert all(name.startswith(ARM_LINK_PREFIXES) for name in seen), f"non-arm links in view: {seen}"


def test_body_mask_equals_the_non_green_pixels(scene):
    rng = np.random.default_rng(5)
    for m in ARM.sample(rng, 8):
        rgb, mask = scene.render(m)
        green = rgb[~mask]
        # The wall renders as one flat green; the arm never shows that exact colour.
        wall_colour = np.unique(green.reshape(-1, 3), axis=0)
        assert len(wall_colour) == 1 and wall_colour[0][0] == 0 and wall_colour[0][2] == 0
        non_green = (rgb != wall_colour[0]).any(-1)
        np.testing.assert_array_equal(non_green, mask)


def test_posture_is_set_at_once_and_is_repeatable(scene):
    a, ma = scene.render([0.8, -0.2, 0.3, 0.1])
    scene.render([-1.0, -1.0, 1.0, -1.0])
    b, mb = scene.render([0.8, -0.2, 0.3, 0.1])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ma, mb)


def test_bad_posture_is_refused(scene):
    with pytest.raises(ValueError, match="RShoulderPitch = 3 rad is outside"):
        scene.set_posture([3.0, -0.5, 0.5, 0.0])


def test_two_scenes_side_by_side():
    with PepperScene() as a, PepperScene() as b:
        assert a.client != b.client
        ra, _ = a.render([0.0, -0.5, 0.5, 0.0])
        b.render([1.0, -1.0, 0.0, 1.0])
        ra2, _ = a.render()
        np.testing.assert_array_equal(ra, ra2)
