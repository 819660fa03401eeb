"""Scenarios beyond the paper: the geometry each one promises."""

import json

import numpy as np
import pytest

from bodyimage_lite.analysis import object_in_mask
from bodyimage_lite.config import ARM, HEAD_ARM, SettingError, ThresholdConfig, profile
from bodyimage_lite.dataset import generate_arrays, load_dataset, save_dataset, synthesize
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.figures import sweep_figure
from bodyimage_lite.inference import joint_sweeps, predict
from bodyimage_lite.report import results_table
from bodyimage_lite.runs import PRETRAINED, load_model, load_threshold
from bodyimage_lite.scenarios import make_scenario
from bodyimage_lite.scene import PepperScene
from bodyimage_lite.threshold import threshold_for_model
from bodyimage_lite.training import train


@pytest.fixture(scope="module")
def plain_backgrounds():
    return lambda rng: np.full((240, 320, 3), 90, np.uint8)


def _sample(scene, scenario, motor, seed=0, backgrounds=None):
    rng = np.random.default_rng(seed)
    return synthesize(scene, backgrounds, np.asarray(motor), rng, scenario=scenario)


def test_the_tool_follows_the_hand(scene, plain_backgrounds):
    tool = make_scenario("tool")
    tool.attach(scene)
    body = tool.objects["tool"][0]
    for motor in ([0.0, -0.5, 0.5, 0.0], [0.6, -0.2, 0.9, -0.7]):
        _sample(scene, tool, motor, backgrounds=plain_backgrounds)
        hand, rot = scene.link_pose("r_hand")
        pos, _ = scene.pb.getBasePositionAndOrientation(body, physicsClientId=scene.client)
        in_hand = rot.T @ (np.asarray(pos) - hand)  # the stick's centre in the hand's frame
        np.testing.assert_allclose(in_hand, [0.04 + 0.125, 0, 0], atol=1e-6)
    scene.pb.removeBody(body, physicsClientId=scene.client)


def test_the_distractor_does_not_depend_on_the_motor_state(scene, plain_backgrounds):
    distractor = make_scenario("distractor")
    distractor.attach(scene)
    poses = []
    for motor in ([0.0, -0.5, 0.5, 0.0], [0.9, -0.9, 0.1, 0.8]):
        s = _sample(scene, distractor, motor, seed=3, backgrounds=plain_backgrounds)
        poses.append(
            [
                scene.pb.getBasePositionAndOrientation(b, physicsClientId=scene.client)[0]
                for b in distractor.objects["distractor"]
            ]
        )
        assert s["extra_coverage"]["distractor"].sum() > 0  # in view
    np.testing.assert_allclose(poses[0], poses[1])  # same random stream, other posture: same poses
    for b in distractor.objects["distractor"]:
        scene.pb.removeBody(b, physicsClientId=scene.client)


def test_the_light_changes_the_arm_but_not_its_mask(scene, plain_backgrounds):
    lighting = make_scenario("lighting")
    motor = [0.2, -0.6, 0.8, 0.3]
    a = _sample(scene, lighting, motor, seed=1, backgrounds=plain_backgrounds)
    b = _sample(scene, lighting, motor, seed=2, backgrounds=plain_backgrounds)
    np.testing.assert_array_equal(a["mask"], b["mask"])
    assert a["mask"].sum() > 500
    arm = a["mask"]
    assert np.abs(a["render"][arm].astype(int) - b["render"][arm]).mean() > 5


def test_scenario_data_sets_store_a_coverage_per_object(tmp_path):
    arrays = generate_arrays(4, seed=2, workers=1, progress=False, scenario="tool")
    assert arrays["meta"]["scenario"] == "tool" and arrays["tool_coverage"].shape == (4, 60, 80)
    paper = generate_arrays(4, seed=2, workers=1, progress=False)
    np.testing.assert_array_equal(arrays["motor"], paper["motor"])
    ds = load_dataset(save_dataset(arrays, tmp_path / "tool.npz"))
    assert set(ds.extra_coverage) == {"tool"}
    np.testing.assert_array_equal(ds.extra_coverage["tool"], arrays["tool_coverage"])
    assert ARM.n_joints == ds.motor.shape[1]
    with pytest.raises(SettingError, match="scenario must be one of"):
        generate_arrays(2, scenario="juggling")


def test_the_head_joints_move_the_camera():
    scene = PepperScene(arm=HEAD_ARM)
    try:
        arm = [0.0, -0.5, 0.5, 0.0]
        a, _ = scene.render(arm + [-0.7, -0.25])
        b, _ = scene.render(arm + [-0.6, -0.2])
        assert np.abs(a.astype(int) - b).mean() > 1  # the view changed with the head alone
        c, _ = scene.render(arm + [-0.7, -0.25])
        np.testing.assert_array_equal(a, c)
    finally:
        scene.close()


def test_six_dimensions_through_train_predict_and_evaluate(tmp_path):
    """A ``head`` data set has 6 motor dimensions; the model records its joints and predict,
    evaluate and the figures take the motor dimension from it."""

    ds = load_dataset(
        save_dataset(
            generate_arrays(16, seed=4, workers=1, progress=False, scenario="head"), tmp_path / "head.npz"
        )
    )
    assert ds.motor.shape == (16, 6) and ds.arm.joint_names[-2:] == ("HeadYaw", "HeadPitch")
    result = train(ds, tmp_path / "run", profile("ci", iterations=4), progress=False)
    model, _ = load_model(result.model_file)
    assert model.config.n_motor == 6 and model.config.joints == ds.arm.joint_names
    s_hat, _e_hat = predict(model, ds.motor[:3])
    assert s_hat.shape == (3, 60, 80, 3)
    with pytest.raises(ValueError, match="HeadYaw"):
        predict(model, ds.motor[:1, :4])  # four angles for a six-joint model: said plainly
    choice, _ = threshold_for_model(
        model, ds.motor, ThresholdConfig(require_body_mode=False, max_values=2000)
    )
    assert np.isfinite(choice.threshold)
    assert len(sweep_figure(joint_sweeps(model, n_steps=3), choice.threshold).axes) == 2 * 6 * 3


def test_object_in_mask_counts_the_objects_components():
    cov = np.zeros((2, 4, 4), np.float32)
    cov[0, 0, :2] = 1.0  # two object pixels in sample 0, none in sample 1
    pred = np.zeros((2, 4, 4, 3), bool)
    pred[0, 0, 0] = True  # one pixel fully taken, the other in one channel only
    pred[0, 0, 1, 0] = True
    r = object_in_mask(pred, cov)
    assert r["n_components"] == 6 and r["share"] == pytest.approx(4 / 6)
    assert r["per_sample"][0] == pytest.approx(4 / 6) and np.isnan(r["per_sample"][1])


def test_evaluate_reports_how_much_of_the_tool_the_mask_takes(tmp_path):
    ds = load_dataset(
        save_dataset(
            generate_arrays(24, seed=8, workers=1, progress=False, scenario="tool"), tmp_path / "tool.npz"
        )
    )
    metrics = evaluate("pretrained", ds, ds, out=tmp_path / "eval", figures=False, progress=False)
    tool = metrics["objects"]["tool"]
    assert 0 <= tool["share_in_body_mask"] <= 1 and tool["in_view"] > 0
    assert "tool: share of its components in the body mask" in results_table(metrics)


@pytest.mark.parametrize("name", ["tool", "distractor"])
def test_the_shipped_scenario_models_load_with_their_threshold_and_metrics(name):
    folder = PRETRAINED / "scenarios" / name
    model, _ = load_model(folder / "model.pt")
    assert model.config.joints == ARM.joint_names
    assert 0 < load_threshold(folder / "model.pt")["threshold"] < 0.3
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["n_test"] == 2000 and 0 <= metrics["objects"][name]["share_in_body_mask"] <= 1
