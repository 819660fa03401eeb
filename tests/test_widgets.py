"""The motor-space explorer: what a student sees changes when a slider moves; bad values are refused."""

import numpy as np
import pytest
import torch

from bodyimage_lite.config import ARM, ModelConfig
from bodyimage_lite.model import BodyImageNet
from bodyimage_lite.widgets import MotorExplorer, sweep_views


@pytest.fixture(scope="module")
def net():
    """A seeded, untrained network: its outputs depend on the motor state, which is all these tests need."""
    torch.manual_seed(0)
    return BodyImageNet(ModelConfig(filters=8)).eval()


@pytest.fixture
def explorer(net):
    return MotorExplorer(net, threshold=0.1)


def test_views_have_the_shapes_and_meaning_the_lesson_shows(explorer):
    v = explorer.views()
    assert set(v) == {"image", "error", "mask", "masked"}
    assert all(a.shape == (60, 80, 3) for a in v.values())
    assert v["mask"].dtype == bool
    assert np.array_equal(v["mask"], v["error"] <= 0.1)
    assert np.allclose(v["masked"][~v["mask"]], 1.0)  # masked-out components are white
    assert np.allclose(v["masked"][v["mask"]], v["image"][v["mask"]])


def test_start_posture_is_the_middle_of_every_range(explorer):
    assert np.allclose(explorer.motor, [0.0, -0.5, 0.5, 0.0])


def test_sliders_cover_exactly_the_babbling_ranges(explorer):
    explorer.widget()
    for name, (lo, hi) in zip(ARM.joint_names, ARM.joint_ranges):
        s = explorer.sliders[name]
        assert (s.min, s.max) == (lo, hi)
        assert lo <= s.value <= hi


def test_moving_shoulder_pitch_slider_changes_what_the_student_sees(explorer):
    explorer.widget()
    before_png, before_caption = explorer.image.value, explorer.label.value
    before = explorer.views()["image"].copy()
    explorer.sliders["RShoulderPitch"].value = 0.9
    assert explorer.joints["RShoulderPitch"] == pytest.approx(0.9)
    after = explorer.views()["image"]
    assert np.abs(after - before).max() > 1e-3  # the predicted image changed
    assert explorer.image.value != before_png  # and the picture on screen was redrawn
    assert "RShoulderPitch = +0.90" in explorer.label.value and explorer.label.value != before_caption


def test_threshold_slider_redraws_the_mask(explorer):
    explorer.widget()
    explorer.t_slider.value = 0.0
    none = explorer.views()["mask"].mean()
    png = explorer.image.value
    explorer.t_slider.value = 0.5
    assert explorer.views()["mask"].mean() > none
    assert explorer.image.value != png


def test_set_joint_moves_the_slider_too(explorer):
    explorer.widget()
    explorer.set_joint("RElbowYaw", -0.25)
    assert explorer.sliders["RElbowYaw"].value == pytest.approx(-0.25)


def test_out_of_range_values_are_refused_naming_joint_and_range(explorer):
    with pytest.raises(ValueError, match=r"RElbowRoll = 1\.5 rad is outside its sampling range \[0, 1\] rad"):
        explorer.set_joint("RElbowRoll", 1.5)
    with pytest.raises(ValueError, match=r"RShoulderRoll .*\[-1, 0\]"):
        explorer.set_motor([0.0, 0.3, 0.5, 0.0])
    with pytest.raises(ValueError, match=r"RShoulderPitch is NaN"):
        explorer.set_motor({"RShoulderPitch": float("nan")})
    with pytest.raises(ValueError, match="no joint 'LShoulderPitch'"):
        explorer.set_joint("LShoulderPitch", 0.0)
    assert np.allclose(explorer.motor, [0.0, -0.5, 0.5, 0.0])  # a refused value changes nothing


def test_sweep_views_cross_one_joint_from_end_to_end(net):
    motor, s_hat, e_hat = sweep_views(net, "RElbowRoll", n_steps=5)
    assert np.allclose(motor[:, 2], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert np.allclose(motor[:, [0, 1, 3]], [0.0, -0.5, 0.0])
    assert s_hat.shape == e_hat.shape == (5, 60, 80, 3)


def test_with_the_pretrained_model_the_arm_mask_follows_the_shoulder():
    from bodyimage_lite.runs import PRETRAINED, load_model, load_threshold

    path = PRETRAINED / "model.pt"
    record = load_threshold(path) if path.exists() else None
    if not record or record.get("threshold") is None:
        pytest.skip("no pretrained model with a threshold in data/pretrained/")
    model, _ = load_model(path)
    ex = MotorExplorer(model, record["threshold"])
    ex.widget()
    start = ex.views()["mask"].copy()  # the reference posture: the arm is in view
    assert start.mean() > 0.01, "at the reference posture the pretrained model predicts no body at all"
    for pitch in (-0.5, 0.5):  # (at -1 and +1 the arm leaves the view: both masks would be empty)
        ex.sliders["RShoulderPitch"].value = pitch
        changed = (ex.views()["mask"] != start).mean()
        assert changed > 0.02, f"RShoulderPitch = {pitch} changed only {changed:.2%} of the mask"
