"""The explorer of a model of other joints than the paper's four: the ``head`` scenario's six.

A 6-joint model (the paper's arm joints, HeadYaw, HeadPitch) gets a slider per joint; the map, the
sweep player, the worst-sample button and the nearest training posture are in its joints; the true
render moves the camera with the head, as the ``head`` data set does, and the stick figure's camera
follows it as pybullet's does; errors list the model's joints; the Voila app serves such a model
when told to. A 4-joint model goes the paper's way, unchanged (tests/test_explorer.py has the rest).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from bodyimage_lite import meshes, runfiles, runs
from bodyimage_lite.config import ARM, HEAD_ARM, PAPER_JOINTS, ModelConfig
from bodyimage_lite.dataset import generate_arrays, load_dataset, save_dataset, synthesize
from bodyimage_lite.explorer import MotorExplorer, app, draw, kinematics, truth
from bodyimage_lite.explorer import browser as B
from bodyimage_lite.explorer.ui import PLAYING
from bodyimage_lite.inference import predict, sweep_views
from bodyimage_lite.model import BodyImageNet
from bodyimage_lite.scenarios import make_scenario
from bodyimage_lite.scene import PepperScene

HEAD_JOINTS = HEAD_ARM.joint_names
REFERENCE_6 = [0.0, -0.5, 0.5, 0.0, -0.7, -0.25]  # the middle of every range (rad)


@pytest.fixture(scope="module")
def net6():
    """A seeded, untrained 6-joint network: its outputs depend on all six angles."""
    torch.manual_seed(0)
    return BodyImageNet(ModelConfig(filters=8, n_motor=6, joints=HEAD_JOINTS)).eval()


@pytest.fixture(scope="module")
def net4():
    torch.manual_seed(0)
    return BodyImageNet(ModelConfig(filters=8)).eval()


@pytest.fixture(scope="module")
def head_scene():
    """The simulator babbling the head too: its camera moves with HeadYaw and HeadPitch."""

    s = PepperScene(arm=HEAD_ARM)
    yield s
    s.close()


@pytest.fixture
def head_explorer(net6, head_scene):
    ex = MotorExplorer(net6, threshold=0.1, truth=head_scene)
    ex.widget()
    return ex


def _black(rng):
    return np.zeros((240, 320, 3), np.uint8)


def test_a_six_joint_model_gets_a_slider_per_joint_over_its_ranges(net6):
    ex = MotorExplorer(net6, threshold=0.1, truth=None)
    ex.widget()
    assert ex.joint_names == HEAD_JOINTS and np.allclose(ex.motor, REFERENCE_6)
    assert list(ex.ui.sliders) == list(HEAD_JOINTS)
    for name, (lo, hi) in zip(HEAD_JOINTS, HEAD_ARM.joint_ranges):
        s = ex.ui.sliders[name]
        assert (s.min, s.max) == (lo, hi) and lo <= s.value <= hi
        assert f"bi-joint-{name}" in ex.ui.joint_rows[name]._dom_classes
    ui = ex.ui
    assert ui.map_x.options == ui.map_y.options == ui.play_joint.options == HEAD_JOINTS
    assert "data-joints='6'" in ui.status.value  # what the browser waits for
    before = ex.views()["image"].copy()
    ex.ui.sliders["HeadPitch"].value = -0.2
    assert np.abs(ex.views()["image"] - before).max() > 1e-4  # the model sees the head angle
    assert "HeadPitch = -0.20" in ex.ui.caption.value


def test_moving_head_yaw_moves_the_camera_of_the_true_render(head_explorer, head_scene):
    ex, ui = head_explorer, head_explorer.ui
    render, posture = ex.truth().image.copy(), ui.panels["posture"].value
    ex.ui.sliders["HeadYaw"].value = -0.6
    tr = ex.truth()
    assert np.abs(tr.image.astype(int) - render).mean() > 1  # the view turned with the head
    assert ui.panels["posture"].value != posture  # so did the stick figure's camera
    # the truth is the head data set's sample of this posture, and the mask, scores follow it
    s = synthesize(head_scene, _black, ex.motor, np.random.default_rng(0), scenario=make_scenario("head"))
    assert np.array_equal(tr.image, s["render"]) and np.array_equal(tr.clean, s["clean"])
    assert np.array_equal(tr.mask, s["coverage"] >= 0.5)
    assert ex.scores()["true_fraction"] == pytest.approx(tr.mask.mean())
    assert ex.agreement().shape == tr.mask.shape and ex.truth_note() == ""


def test_errors_list_the_models_joints(head_explorer, net6, net4, scene):
    ex = head_explorer
    with pytest.raises(ValueError, match=r"no joint 'LShoulderPitch'.*RElbowYaw, HeadYaw, HeadPitch"):
        ex.set_joint("LShoulderPitch", 0.0)
    with pytest.raises(ValueError, match=r"needs 6 joint angles .*HeadYaw, HeadPitch\); got .* \(4,\)"):
        ex.set_motor([0.0, -0.5, 0.5, 0.0])
    with pytest.raises(
        ValueError, match=r"HeadPitch = 0\.3 rad is outside its sampling range \[-0\.35, -0\.15\]"
    ):
        ex.set_joint("HeadPitch", 0.3)
    with pytest.raises(ValueError, match=r"no joint 'HeadYaw'; .* are RShoulderPitch, .*, RElbowYaw$"):
        MotorExplorer(net4, 0.1, truth=None).set_joint("HeadYaw", -0.7)  # a 4-joint model has no head
    assert np.allclose(ex.motor, REFERENCE_6)
    # the session's scene sets only the arm: a head model's truth cannot be its render
    with pytest.raises(
        ValueError, match=r"scene sets the joints .*RElbowYaw but the model's are .*HeadPitch"
    ):
        MotorExplorer(net6, 0.1, truth=scene).truth()


def test_map_play_worst_and_nearest_are_in_the_models_joints(head_explorer, net6):
    ex, ui = head_explorer, head_explorer.ui
    jm = ex.compute_map("HeadYaw", "HeadPitch", steps=3)
    assert jm.motors.shape == (3, 3, 6) and np.allclose(jm.x_values, [-0.85, -0.7, -0.55])
    assert np.allclose(jm.motors[..., :4], ex.motor[:4])  # the arm held
    _, e = predict(net6, jm.motors[2, 0][None])
    assert jm.values[2, 0] == pytest.approx((e <= 0.1).mean(), abs=1e-6)
    ex.go_to_cell(2, 0)
    assert ex.joints["HeadYaw"] == pytest.approx(-0.85) and ex.joints["HeadPitch"] == pytest.approx(-0.15)
    ui.play_joint.value = "HeadPitch"
    setattr(ui.play, PLAYING, True)  # starts at the step nearest the current HeadPitch, the range's end
    assert ui.play.value == ui.sweep_steps - 1
    ui.play.value = ui.sweep_steps - 1
    assert ex.joints["HeadPitch"] == pytest.approx(-0.15) and ui.play.value == ui.sweep_steps - 1
    ui.play.value = 0
    assert ex.joints["HeadPitch"] == pytest.approx(-0.35)
    motor, s_hat, _ = sweep_views(net6, "HeadYaw", n_steps=3)
    assert np.allclose(motor[:, 4], [-0.85, -0.7, -0.55]) and np.allclose(
        motor[:, [0, 1, 2, 3, 5]], [0, -0.5, 0.5, 0, -0.25]
    )
    assert s_hat.shape == (3, 60, 80, 3)

    postures = HEAD_ARM.sample(np.random.default_rng(0), 5)
    values = np.array([0.9, 0.2, 0.5, 0.1, 0.8])
    other = MotorExplorer(net6, 0.1, truth=None, training=postures, test_scores=(postures, values))
    other.widget()
    other.ui.worst_button.click()
    assert np.allclose(other.motor, postures[3]) and "#3, the worst of 5" in other.ui.readouts["worst"].value
    other.set_motor(postures[1] + np.array([0, 0, 0, 0, 0.01, 0.0]) * np.sign(-0.7 - postures[1, 4]))
    d, i = other.nearest_training()
    assert i == 1 and d == pytest.approx(0.01)  # the head's angle counts in the distance
    four = (ARM.sample(np.random.default_rng(0), 2), [0.0, 1.0])
    with pytest.raises(ValueError, match="needs 6 joint angles"):
        _ = MotorExplorer(net6, 0.1, truth=None, test_scores=four).test_scores


def test_the_stick_figures_camera_follows_the_head_as_pybullets_does(head_scene, link_frame):
    def frame(name):
        return link_frame(head_scene, name)

    for motor in HEAD_ARM.sample(np.random.default_rng(5), 3):
        head_scene.set_posture(motor)
        origin, rot = frame("torso")
        cam, forward = kinematics.camera_pose(*kinematics.head_angles(motor, HEAD_JOINTS))
        pos, r = frame("CameraBottom_frame")
        assert np.allclose(rot.T @ (pos - origin), cam, atol=1e-5)
        assert np.allclose(rot.T @ r[:, 0], forward, atol=1e-5)
        wrist = kinematics.arm_points(motor, HEAD_JOINTS)["wrist"]
        assert np.allclose(rot.T @ (frame("r_wrist")[0] - origin), wrist, atol=1e-5)
    # the head moves only the camera in the figure: the arm is drawn where the four arm joints put it
    a = draw.stick_figure(REFERENCE_6, joints=HEAD_JOINTS)
    b = draw.stick_figure([0.0, -0.5, 0.5, 0.0, -0.55, -0.15], joints=HEAD_JOINTS)
    assert a.shape == b.shape == (150, 450, 3) and np.abs(a.astype(int) - b).sum() > 0


def test_a_four_joint_model_takes_the_papers_path_unchanged(net4):
    ex = MotorExplorer(net4, 0.1, truth=None)
    ex.widget()
    assert ex.arm is ARM and list(ex.ui.sliders) == list(PAPER_JOINTS)
    assert "data-joints='4'" in ex.ui.status.value
    m = [0.3, -0.2, 0.7, -0.4]
    assert np.array_equal(draw.stick_figure(m), draw.stick_figure(m, joints=PAPER_JOINTS))
    fixed_head = draw.stick_figure(m + [-0.7, -0.253], joints=HEAD_JOINTS)  # the paper's head, drawn live
    assert np.abs(fixed_head.astype(int) - draw.stick_figure(m)).mean() < 0.5
    assert kinematics.head_angles(m) == (-0.7, -0.253)
    with pytest.raises(ValueError, match=r"needs 4 joint angles .*RElbowYaw\); got .* \(6,\)"):
        ex.set_motor(REFERENCE_6)


def test_a_head_test_set_stands_in_for_the_truth_without_meshes(net6, net4, tmp_path, monkeypatch):
    ds = load_dataset(
        save_dataset(
            generate_arrays(6, seed=4, workers=1, progress=False, scenario="head"), tmp_path / "h.npz"
        )
    )
    # sample i's motor state is drawn first, whatever the scenario: regenerated without the file
    assert np.array_equal(truth.dataset_postures(4, 6, HEAD_JOINTS), ds.motor)
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    ex = MotorExplorer(net6, 0.1, test_set=ds)
    ex.set_motor(ds.motor[2])
    assert ex.truth_source.kind == "nearest sample" and np.array_equal(ex.truth().clean, ds.clean[2])
    with pytest.raises(ValueError, match=r"data set's motor states are the joints .*HeadPitch"):
        MotorExplorer(net4, 0.1, test_set=ds).truth()
    assert [p.name for p, _ in truth.test_set_paths(HEAD_JOINTS)] == ["head_test.npz"]
    if not (runs.REPO_ROOT / "data" / "scenarios" / "head_test.npz").exists():
        note = MotorExplorer(net6, 0.1).truth_note()
        assert "--scenario head --out data/scenarios/head_test.npz" in note


def _run_folder(tmp_path, net6) -> Path:
    """A run folder of the 6-joint model: model.pt, threshold.json, config.json, an evaluation."""
    run = tmp_path / "head_run"
    runs.save_model(net6, run / "model.pt")
    runs.write_json(run / "threshold.json", {"threshold": 0.07})
    runs.write_json(run / "config.json", {"data": {"seed": 3, "n": 20, "scenario": "head"}})
    runs.save_npz(run / "per_sample_metrics.npz", mask_match=np.linspace(0.9, 0.1, 7))
    return run


def test_the_app_serves_the_model_it_is_told_to(net6, tmp_path, monkeypatch):
    run = _run_folder(tmp_path, net6)
    monkeypatch.setenv(app.MODEL_ENV, str(run))
    assert app.chosen_model() == run / "model.pt"
    ex = app.make_explorer()
    assert ex.joint_names == HEAD_JOINTS and ex.threshold == pytest.approx(0.07)
    assert np.array_equal(ex.nearest_posture.postures, truth.dataset_postures(3, 20, HEAD_JOINTS))
    motors, _values = ex.test_scores
    assert motors.shape == (7, 6) and np.array_equal(motors, truth.dataset_postures(1, 7, HEAD_JOINTS))
    assert ex.worst_test(0)[0] == 6
    monkeypatch.setenv(app.MODEL_ENV, str(tmp_path / "nowhere"))
    # the app's kernel imports no torch, so no runs: its model files' errors come from runfiles
    with pytest.raises(runfiles.ModelFileError, match="no model at"):
        app.chosen_model()
    monkeypatch.setenv(app.MODEL_ENV, "pretrained")
    assert app.chosen_model() is None  # the shipped model, as without the variable


@pytest.mark.browser
def test_the_voila_app_shows_six_sliders_for_a_head_model(net6, tmp_path):
    """``BODYIMAGE_EXPLORER_MODEL=<run> make explorer`` in headless Chromium: six sliders, and
    typing a HeadYaw angle turns the true render."""
    try:
        B.check_playwright()
        chromium = B.find_chromium()
    except B.BrowserUnavailable as e:
        pytest.skip(f"no headless browser here: {e}")
    from playwright.sync_api import sync_playwright  # optional: checked just above, skipped without it

    run = _run_folder(tmp_path, net6)
    out = runs.REPO_ROOT / "build" / "browser"
    port = B.free_port()
    env = {**os.environ, app.MODEL_ENV: str(run)}
    with (
        B.serve(B.voila_command(port), port, out / "voila_head.log", env=env, timeout=120),
        sync_playwright() as p,
    ):
        browser = B.launch(p, chromium)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1600})
            page.goto(f"http://127.0.0.1:{port}/", timeout=120_000)
            B.wait_for_app(page, timeout=120)
            assert page.locator(".bi-joint .bi-entry input").count() == 6
            for joint in HEAD_JOINTS:
                assert page.locator(f".bi-joint-{joint} .bi-entry input").is_visible(), joint
            before = B.panel_digests(page)
            count = B.update_count(page)
            B.set_slider_by_typing(page, "HeadYaw", -0.6)
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count > {count}"
            )
            after = B.panel_digests(page)
            assert after[".bi-panel-render"] != before[".bi-panel-render"], "the true render did not turn"
            page.screenshot(path=str(out / "app_head.png"), full_page=True)
        finally:
            browser.close()
