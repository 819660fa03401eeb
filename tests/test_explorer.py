"""The motor-space explorer (bodyimage_lite.explorer), from Python.

What a student sees changes when a slider moves; bad values are refused; the truth panels are the
simulator's render made into ground truth as the data set makes it (or, without Pepper's meshes,
the nearest test sample, saying so); the scores are the paper's; the stick figure's kinematics
are pybullet's; the map, the sweep player and the worst-sample button go where they say.
The same app in a real browser: tests/test_browser.py.
"""

import importlib.util
import json
import re

import numpy as np
import pytest
import torch

from bodyimage_lite import meshes, runs
from bodyimage_lite.analysis import sweep_against_truth
from bodyimage_lite.config import ARM, ModelConfig
from bodyimage_lite.dataset import generate_arrays, synthesize
from bodyimage_lite.explorer import MotorExplorer, app, draw, kinematics, truth
from bodyimage_lite.explorer.ui import PANELS, PLAYING
from bodyimage_lite.explorer.views import MIN_ARM_SHARE, parse_angle
from bodyimage_lite.formatting import percent
from bodyimage_lite.inference import predict, sweep_views
from bodyimage_lite.masks import pixel_agreement
from bodyimage_lite.metrics import appearance_match, mask_match
from bodyimage_lite.model import BodyImageNet

REFERENCE = [0.0, -0.5, 0.5, 0.0]


@pytest.fixture(scope="module")
def net():
    """A seeded, untrained network: its outputs depend on the motor state, which is all these tests need."""
    torch.manual_seed(0)
    return BodyImageNet(ModelConfig(filters=8)).eval()


@pytest.fixture
def explorer(net):
    return MotorExplorer(net, threshold=0.1, truth=None)


@pytest.fixture
def with_truth(net, scene):
    """An explorer whose truth is the simulator (the session's scene), with its widget built."""
    ex = MotorExplorer(net, threshold=0.1, truth=scene)
    ex.widget()
    return ex


@pytest.fixture(scope="module")
def pretrained():
    path = runs.PRETRAINED / "model.pt"
    record = runs.load_threshold(path) if path.exists() else None
    if not record or record.get("threshold") is None:
        pytest.skip("no pretrained model with a threshold in data/pretrained/")
    model, _ = runs.load_model(path)
    return model, record["threshold"]


def _black(rng):
    return np.zeros((240, 320, 3), np.uint8)


# --- the network's views ---------------------------------------------------------------------------
def test_views_have_the_shapes_and_meaning_the_lesson_shows(explorer):
    v = explorer.views()
    assert set(v) == {"image", "error", "mask", "masked"}
    assert all(a.shape == (60, 80, 3) for a in v.values())
    assert v["mask"].dtype == bool
    assert np.array_equal(v["mask"], v["error"] <= 0.1)
    assert np.allclose(v["masked"][~v["mask"]], 1.0)  # masked-out components are white
    assert np.allclose(v["masked"][v["mask"]], v["image"][v["mask"]])


def test_start_posture_is_the_middle_of_every_range(explorer):
    assert np.allclose(explorer.motor, REFERENCE)


def test_sliders_cover_exactly_the_babbling_ranges(explorer):
    explorer.widget()
    for name, (lo, hi) in zip(ARM.joint_names, ARM.joint_ranges):
        s = explorer.ui.sliders[name]
        assert (s.min, s.max) == (lo, hi)
        assert lo <= s.value <= hi


def test_moving_shoulder_pitch_slider_changes_what_the_student_sees(explorer):
    explorer.widget()
    before_png, before_caption = explorer.ui.panels["image"].value, explorer.ui.caption.value
    before = explorer.views()["image"].copy()
    explorer.ui.sliders["RShoulderPitch"].value = 0.9
    assert explorer.joints["RShoulderPitch"] == pytest.approx(0.9)
    after = explorer.views()["image"]
    assert np.abs(after - before).max() > 1e-3  # the predicted image changed
    assert explorer.ui.panels["image"].value != before_png  # and the picture on screen was redrawn
    assert (
        "RShoulderPitch = +0.90" in explorer.ui.caption.value and explorer.ui.caption.value != before_caption
    )


def test_threshold_slider_redraws_the_mask_and_the_marker_on_the_colour_bar(explorer):
    explorer.widget()
    explorer.ui.t_slider.value = 0.0
    none = explorer.views()["mask"].mean()
    png, bar = explorer.ui.panels["mask"].value, explorer.ui.colour_bar.value
    explorer.ui.t_slider.value = 0.15
    assert explorer.threshold == pytest.approx(0.15)
    assert explorer.views()["mask"].mean() > none
    assert explorer.ui.panels["mask"].value != png
    bar2 = explorer.ui.colour_bar.value
    assert bar2 != bar and "T = 0.150" in bar2
    assert "bottom:50.0%" in bar2  # T = 0.15 is half-way up the 0..0.3 colour bar


def test_set_joint_moves_the_slider_too(explorer):
    explorer.widget()
    explorer.set_joint("RElbowYaw", -0.25)
    assert explorer.ui.sliders["RElbowYaw"].value == pytest.approx(-0.25)


def test_out_of_range_values_are_refused_naming_joint_and_range(explorer):
    with pytest.raises(ValueError, match=r"RElbowRoll = 1\.5 rad is outside its sampling range \[0, 1\] rad"):
        explorer.set_joint("RElbowRoll", 1.5)
    with pytest.raises(ValueError, match=r"RShoulderRoll .*\[-1, 0\]"):
        explorer.set_motor([0.0, 0.3, 0.5, 0.0])
    with pytest.raises(ValueError, match=r"RShoulderPitch is NaN"):
        explorer.set_motor({"RShoulderPitch": float("nan")})
    with pytest.raises(ValueError, match="no joint 'LShoulderPitch'"):
        explorer.set_joint("LShoulderPitch", 0.0)
    with pytest.raises(ValueError, match="a number >= 0"):
        explorer.set_threshold(-0.1)
    assert np.allclose(explorer.motor, REFERENCE)  # a refused value changes nothing


def test_sweep_views_cross_one_joint_from_end_to_end(net):
    motor, s_hat, e_hat = sweep_views(net, "RElbowRoll", n_steps=5)
    assert np.allclose(motor[:, 2], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert np.allclose(motor[:, [0, 1, 3]], [0.0, -0.5, 0.0])
    assert s_hat.shape == e_hat.shape == (5, 60, 80, 3)


def test_one_slider_change_is_one_redraw_of_every_panel(with_truth):
    ui = with_truth.ui
    before = {name: img.value for name, img in ui.panels.items()}
    count = ui.count
    with_truth.ui.sliders["RShoulderPitch"].value = 0.3
    assert ui.count == count + 1
    assert re.search(rf"data-count='{count + 1}'", ui.status.value) and "ms in the kernel" in ui.status.value
    changed = {name for name in PANELS if ui.panels[name].value != before[name]}
    assert {"image", "error", "render", "posture"} <= changed, changed
    # a change from code (set_joint) moves the slider without a second redraw
    with_truth.set_joint("RElbowYaw", 0.4)
    assert ui.count == count + 2 and with_truth.ui.sliders["RElbowYaw"].value == pytest.approx(0.4)


def test_a_browser_snapping_a_value_to_the_step_is_not_a_change(with_truth):
    ui = with_truth.ui
    with_truth.set_motor([0.1234, -0.5, 0.5, 0.0])  # a test sample's angle, off the 0.01 grid
    count = ui.count
    with_truth.ui.sliders["RShoulderPitch"].value = 0.12  # what the browser's slider sends back
    assert ui.count == count and with_truth.motor[0] == pytest.approx(0.1234)


def test_error_map_is_the_mean_error_through_the_colour_map(explorer):
    e = explorer.views()["error"].mean(axis=2)
    expected = draw.colourise(e, explorer.error_vmax)
    assert np.array_equal(explorer.error_map(), expected)
    table = draw.colour_table()
    assert np.array_equal(draw.colourise(np.array([[0.0, 0.3, 5.0]]), 0.3)[0], table[[0, -1, -1]])


# --- the truth -------------------------------------------------------------------------------------
def test_truth_is_the_render_made_into_ground_truth_as_the_data_set_makes_it(with_truth, scene):
    with_truth.set_motor([0.2, -0.4, 0.6, 0.1])
    tr = with_truth.truth()
    s = synthesize(scene, _black, with_truth.motor, np.random.default_rng(0))
    assert tr.image.shape == (240, 320, 3) and np.array_equal(tr.image, s["render"])
    assert np.array_equal(tr.mask, s["coverage"] >= 0.5)
    assert np.array_equal(tr.clean, s["clean"])
    assert with_truth.truth_note() == ""


def test_one_render_per_change_of_posture(net, scene):
    calls = []

    class Counting:
        def render(self, motor):
            calls.append(np.array(motor))
            return scene.render(motor)

    ex = MotorExplorer(net, 0.1, truth=Counting())
    ex.widget()
    n = len(calls)
    ex.ui.t_slider.value = 0.2  # T alone: no new render
    ex.scores(), ex.agreement(), ex.truth()
    assert len(calls) == n
    ex.ui.sliders["RElbowRoll"].value = 0.8
    assert len(calls) == n + 1


def test_scores_and_agreement_are_the_papers_measures_against_the_truth(with_truth):
    with_truth.set_motor([0.0, -0.6, 0.4, 0.3])
    v, tr, sc = with_truth.views(), with_truth.truth(), with_truth.scores()
    clean = tr.clean[None].astype(np.float32) / 255
    assert sc["mask_match"] == pytest.approx(mask_match(v["mask"][None], tr.mask[None])[0])
    assert sc["appearance_match"] == pytest.approx(
        appearance_match(v["image"][None], clean, v["mask"][None], tr.mask[None])[0]
    )
    assert sc["true_fraction"] == pytest.approx(tr.mask.mean())
    code = with_truth.agreement()
    assert np.array_equal(code, pixel_agreement(tr.mask[None], v["mask"][None])[0])
    picture, colours = draw.agreement_image(code), draw.agreement_colours()
    assert np.array_equal(picture, colours[code]) and np.array_equal(
        colours[2], [0x2F, 0x6F, 0xD6]
    )  # missed: blue
    ui = with_truth.ui
    assert percent(sc["mask_match"]) in ui.readouts["mask_match"].value
    assert percent(sc["appearance_match"]) in ui.readouts["appearance_match"].value


def test_the_sweep_against_truth_of_lesson_06_agrees_with_the_explorer(with_truth, net, scene):
    motors = np.array([[0.0, -0.5, 0.5, 0.0], [0.4, -0.3, 0.2, -0.6]])
    r = sweep_against_truth(net, 0.1, scene, motors)
    for m, iou in zip(motors, r["iou"]):
        with_truth.set_motor(m)
        assert with_truth.scores()["mask_match"] == pytest.approx(iou)


def test_without_meshes_the_truth_is_the_nearest_test_sample_and_says_so(net, small_dataset, monkeypatch):
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    ex = MotorExplorer(net, 0.1, test_set=small_dataset)
    ex.widget()
    assert ex.truth_source.kind == "nearest sample"
    ex.set_motor(
        small_dataset.motor[5] + np.array([0.001, 0.0, 0.0, 0.0]) * np.sign(-small_dataset.motor[5, 0])
    )
    tr = ex.truth()
    assert np.array_equal(tr.mask, small_dataset.coverage[5] >= 0.5)
    assert np.array_equal(tr.clean, small_dataset.clean[5])
    note = ex.ui.readouts["truth_note"].value
    assert "meshes are not installed" in note and "sample #5" in note and "0.001 rad" in note
    assert ex.scores() is not None  # scored against the stand-in
    assert ex.ui.map_quantity.options == ("body fraction",)  # no rendered mask-match map


def test_without_meshes_or_test_set_there_are_no_truth_panels_and_it_says_how_to_get_them(net, monkeypatch):
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    ex = MotorExplorer(net, 0.1, test_set=None)
    ex.widget()
    assert ex.truth() is None and ex.scores() is None and ex.agreement() is None
    note = ex.ui.readouts["truth_note"].value
    assert "bodyimage setup-pepper" in note and "bodyimage generate" in note
    assert "(no truth)" in ex.ui.readouts["mask_match"].value
    assert ex.ui.panels["render"].value  # a blank picture, not a broken image


# --- the posture and the training set --------------------------------------------------------------
def test_stick_figure_kinematics_are_pybullets(scene, link_frame):
    def frame(name):
        return link_frame(scene, name)

    rng = np.random.default_rng(3)
    for motor in [np.array(REFERENCE), *ARM.sample(rng, 3)]:
        scene.set_posture(motor)
        origin, rot = frame("torso")
        points = kinematics.arm_points(motor)
        for link, point in (("RShoulder", "shoulder"), ("RElbow", "elbow"), ("r_wrist", "wrist")):
            assert np.allclose(rot.T @ (frame(link)[0] - origin), points[point], atol=1e-5), (link, motor)
    cam, forward = kinematics.camera_pose()
    pos, r = frame("CameraBottom_frame")
    assert np.allclose(rot.T @ (pos - origin), cam, atol=1e-5)
    assert np.allclose(rot.T @ r[:, 0], forward, atol=1e-5)


def test_posture_picture_follows_the_joints(explorer):
    a = explorer.posture_image()
    assert a.shape == (150, 450, 3) and a.dtype == np.uint8
    explorer.set_joint("RShoulderPitch", -0.9)
    assert np.abs(explorer.posture_image().astype(int) - a).sum() > 0


def test_kit_postures_are_regenerated_exactly_without_the_data_file(small_dataset):
    assert np.array_equal(truth.dataset_postures(7, 48), small_dataset.motor)  # conftest: seed 7, 48 samples
    train = runs.REPO_ROOT / "data" / "pepper_train.npz"
    if train.exists():
        with np.load(train) as z:
            assert np.array_equal(truth.pretrained_training_postures(), z["motor"])
    else:
        assert np.array_equal(
            truth.dataset_postures(0, 5), generate_arrays(5, seed=0, workers=1, progress=False)["motor"]
        )


def test_nearest_training_posture_in_radians(net):
    training = np.array([[0.0, -0.5, 0.5, 0.0], [0.5, -0.5, 0.5, 0.0], [-0.5, -0.2, 0.1, 0.9]])
    ex = MotorExplorer(net, 0.1, truth=None, training=training)
    ex.widget()
    assert ex.nearest_training() == (pytest.approx(0.0), 0)
    ex.set_motor([0.4, -0.5, 0.5, 0.3])
    d, i = ex.nearest_training()
    assert i == 1 and d == pytest.approx(np.hypot(0.1, 0.3))
    assert "0.316 rad" in ex.ui.readouts["nearest"].value and "#1 of 3" in ex.ui.readouts["nearest"].value
    assert MotorExplorer(net, 0.1, truth=None).nearest_training() is None  # "auto": not the shipped model


# --- the map, the player, the worst samples --------------------------------------------------------
def test_two_joint_map_is_the_body_fraction_over_the_grid(with_truth, net):
    jm = with_truth.compute_map("RShoulderPitch", "RElbowRoll", steps=4)
    assert jm.values.shape == (4, 4) and np.allclose(jm.x_values, np.linspace(-1, 1, 4))
    assert np.allclose(jm.y_values, np.linspace(0, 1, 4))

    _, e = predict(net, jm.motors[2, 1][None])
    assert jm.values[2, 1] == pytest.approx((e <= 0.1).mean(), abs=1e-6)
    assert np.allclose(jm.motors[..., [1, 3]], with_truth.motor[[1, 3]])  # the others held
    with_truth.set_threshold(0.0)
    assert (
        jm.values.max()
        <= with_truth.compute_map("RShoulderPitch", "RElbowRoll", steps=4).values.max() + 1e-12
    )
    with pytest.raises(ValueError, match="two different joints"):
        with_truth.compute_map("RElbowRoll", "RElbowRoll")


def test_mask_match_map_renders_each_cell(with_truth, net, scene):
    jm = with_truth.compute_map("RShoulderPitch", "RShoulderRoll", steps=3, quantity="mask match")
    r = sweep_against_truth(net, 0.1, scene, jm.motors[1])
    assert np.allclose(jm.values[1], r["iou"])


def test_clicking_a_map_cell_sets_the_sliders_there(with_truth):
    ui = with_truth.ui
    n = ui.map_steps
    jm = with_truth.joint_map
    assert (jm.x_joint, jm.y_joint) == ("RShoulderPitch", "RShoulderRoll")
    ui.cells[0][n - 1].click()  # top right: the highest RShoulderRoll, the highest RShoulderPitch
    assert with_truth.ui.sliders["RShoulderPitch"].value == pytest.approx(1.0)
    assert with_truth.ui.sliders["RShoulderRoll"].value == pytest.approx(0.0)
    assert ui.marked_cells() == [(0, n - 1)]
    assert "held joints have moved" not in ui.readouts["map_note"].value
    with_truth.ui.sliders["RElbowYaw"].value = 0.5  # a held joint moves: the map says it is stale
    assert "held joints have moved" in ui.readouts["map_note"].value
    ui.map_button.click()
    assert "held joints have moved" not in ui.readouts["map_note"].value
    assert ui.cells[3][4].style.button_color.startswith("#") and "RShoulderPitch" in ui.cells[3][4].tooltip


def test_play_sweeps_the_chosen_joint(with_truth):
    ui = with_truth.ui
    ui.play_joint.value = "RElbowRoll"
    with_truth.set_joint("RElbowRoll", 0.42)
    setattr(ui.play, PLAYING, True)  # Play pressed: the sweep starts at the step nearest the current angle
    assert ui.play.value == round(0.42 * (ui.sweep_steps - 1))
    assert with_truth.joints["RElbowRoll"] == pytest.approx(0.42)  # starting does not jump
    for k in (ui.play.value + 1, ui.play.value + 3, ui.sweep_steps - 1):
        ui.play.value = k
        assert with_truth.joints["RElbowRoll"] == pytest.approx(k / (ui.sweep_steps - 1))
    setattr(ui.play, PLAYING, False)  # stop: the player goes back to its first step, the posture stays
    ui.play.value = 0
    assert with_truth.joints["RElbowRoll"] == pytest.approx(1.0)
    ui.play_joint.value = "RShoulderPitch"
    assert ui.play.value == 0 and with_truth.joints["RElbowRoll"] == pytest.approx(
        1.0
    )  # choosing does not move


def test_worst_button_goes_to_the_lowest_mask_match_first(net):
    motors = ARM.sample(np.random.default_rng(0), 5)
    values = np.array([0.9, 0.2, 0.5, 0.1, 0.8])
    ex = MotorExplorer(net, 0.1, truth=None, test_scores=(motors, values))
    ex.widget()
    ex.ui.worst_button.click()
    assert np.allclose(ex.motor, motors[3]) and "#3, the worst of 5" in ex.ui.readouts["worst"].value
    ex.ui.worst_button.click()
    assert np.allclose(ex.motor, motors[1]) and "number 2 from the worst" in ex.ui.readouts["worst"].value
    plain = MotorExplorer(net, 0.1, truth=None)
    plain.widget()
    assert plain.ui.worst_button.disabled  # "auto" for a model that is not the shipped one: no scores


def test_worst_skips_frames_where_the_arm_is_barely_in_view(net):
    motors = ARM.sample(np.random.default_rng(0), 4)
    values = np.array([0.0, 0.3, 0.6, 0.9])  # sample 0 scores 0 % only because its frame is (almost) empty
    shares = np.array([0.001, 0.05, 0.02, 0.3])
    ex = MotorExplorer(net, 0.1, truth=None, test_scores=(motors, values, shares))
    ex.widget()
    assert ex.worst_pool == (3, True)
    ex.ui.worst_button.click()
    assert np.allclose(ex.motor, motors[1])
    assert (
        "the worst of the 3 test samples where the arm covers at least 2 %" in ex.ui.readouts["worst"].value
    )


def test_empty_frames_have_their_own_button_emptiest_first(net):
    motors = ARM.sample(np.random.default_rng(0), 4)
    values = np.array([0.0, 0.3, 1.0, 0.9])
    shares = np.array([0.001, 0.05, 0.0, 0.3])  # samples 0 and 2: the arm (almost) out of view
    ex = MotorExplorer(net, 0.1, truth=None, test_scores=(motors, values, shares))
    ex.widget()
    assert ex.empty_frames == 2 and not ex.ui.empty_button.disabled
    assert "2 test postures where the arm covers less than 2 %" in ex.ui.empty_button.tooltip
    ex.ui.empty_button.click()
    assert np.allclose(ex.motor, motors[2])  # no arm at all first
    said = ex.ui.readouts["worst"].value
    assert "#2, one of the 2 empty frames" in said and "covers 0.0 % of the image" in said
    ex.ui.empty_button.click()
    assert np.allclose(ex.motor, motors[0]) and "covers 0.1 %" in ex.ui.readouts["worst"].value
    ex.ui.worst_button.click()  # and "worst" never lands on one of them
    assert np.allclose(ex.motor, motors[1])
    no_shares = MotorExplorer(net, 0.1, truth=None, test_scores=(motors, values))
    no_shares.widget()
    assert no_shares.empty_frames == 0 and no_shares.ui.empty_button.disabled
    with pytest.raises(ValueError, match="less than 2 %"):
        no_shares.go_to_empty()


def test_the_map_marks_cells_where_the_arm_is_out_of_view(net):
    ex = MotorExplorer(net, 0.1, truth=None)
    ex.widget()
    jm = ex.compute_map(steps=3)
    assert jm.out_of_view is None  # a body-fraction map has no truth: nothing to mark
    ex.ui.draw_map()
    assert "×" not in [b.description for row in ex.ui.cells for b in row]
    assert "also marks where the arm is out of view" in ex.ui.map_legend.value
    truth = np.zeros((3, 3, *jm.e_hat.shape[2:4]), bool)
    truth[:, 1:, :30, :40] = True  # the arm over a quarter of the image, except in the first column
    truth[2, 2] = False
    truth[2, 2, :2, :2] = True  # 4 pixels: out of view too
    jm.true_mask, jm.quantity = truth, "mask match"
    jm.rethreshold(0.1)
    np.testing.assert_array_equal(jm.out_of_view, [[1, 0, 0], [1, 0, 0], [1, 0, 1]])
    ex.ui.draw_map()
    marks = [[b.description for b in row] for row in ex.ui.cells]  # row 0 on screen: the top (y high)
    for r, c in [(0, 0), (1, 0), (2, 0), (0, 2)]:
        assert marks[r][c] in ("×", "●"), (r, c, marks)
    assert sum(m == "×" for row in marks for m in row) + sum(m == "●" for row in marks for m in row) >= 4
    assert marks[1][1] in (" ", "●") and "×" not in (marks[1][1], marks[2][1])
    assert "× the arm is (almost) out of view there" in ex.ui.map_legend.value
    assert "a few pixels decide this score" in ex.ui.cells[0][0].tooltip


def test_a_score_that_is_undefined_reads_n_a_and_says_why(scene):
    torch.manual_seed(0)
    sure = BodyImageNet(ModelConfig(filters=8)).eval()
    last = [m for name, m in sure.named_modules() if name.startswith("error_branch") and hasattr(m, "bias")][
        -1
    ]
    with torch.no_grad():
        last.bias.fill_(5.0)  # a large predicted error everywhere: at T = 0.1 nothing is body
    ex = MotorExplorer(sure, threshold=0.1, truth=scene)
    ex.widget()
    ex.set_motor([0.0, -0.6, 0.4, 0.3])  # the arm in view, none of it predicted
    sc = ex.scores()
    assert sc["pred_fraction"] == 0.0 and sc["true_fraction"] > 0
    assert sc["appearance_match"] is None and sc["mask_match"] == 0.0
    readout = ex.ui.readouts["appearance_match"].value
    assert "n/a" in readout and "do not overlap" in readout
    assert "0.0 %" in ex.ui.readouts["mask_match"].value


def test_with_the_pretrained_model_the_arm_mask_follows_the_shoulder(pretrained):
    model, T = pretrained
    ex = MotorExplorer(model, T, truth=None)
    ex.widget()
    start = ex.views()["mask"].copy()  # the reference posture: the arm is in view
    assert start.mean() > 0.01, "at the reference posture the pretrained model predicts no body at all"
    for pitch in (-0.5, 0.5):  # (at -1 and +1 the arm leaves the view: both masks would be empty)
        ex.ui.sliders["RShoulderPitch"].value = pitch
        changed = (ex.views()["mask"] != start).mean()
        assert changed > 0.02, f"RShoulderPitch = {pitch} changed only {percent(changed, 2)} of the mask"


def test_pretrained_worst_test_samples_score_live_as_they_did_in_the_evaluation(pretrained, scene):
    """The shipped per-sample mask match and the regenerated test postures belong together: at each of
    the worst test postures the live mask match against the render is the stored one."""
    model, T = pretrained
    ex = MotorExplorer(model, T, truth=scene)
    assert ex.is_pretrained()
    motors, values = ex.test_scores
    assert motors.shape == (2000, 4) and values.shape == (2000,)
    for rank in (0, 1, 50, ex.worst_pool[0] - 1):
        i, motor, stored = ex.worst_test(rank)
        ex.set_motor(motor)
        live = ex.scores()["mask_match"]  # None: both masks empty, which the evaluation counts as 1
        assert (1.0 if live is None else live) == pytest.approx(stored, abs=1e-6), (rank, i)
        assert ex.truth().mask.mean() >= MIN_ARM_SHARE  # "worst" skips frames with (almost) no arm
    d, i = ex.nearest_training()
    assert 0 <= d < 1 and 0 <= i < 8000
    assert not MotorExplorer(BodyImageNet(ModelConfig(filters=8)), T).is_pretrained()


# --- the app -------------------------------------------------------------------------------------------
def test_the_app_notebook_builds_the_explorer_and_is_not_a_lesson():
    nb = json.loads(app.APP_NOTEBOOK.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert len(code) == 1 and "app.build()" in "".join(code[0]["source"])
    assert all(not c.get("outputs") for c in code)
    spec = importlib.util.spec_from_file_location("nb_conftest", runs.REPO_ROOT / "notebooks" / "conftest.py")
    conftest = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conftest)
    assert conftest.pytest_ignore_collect(app.APP_NOTEBOOK, None) is True  # nbval never runs it
    argv = app.voila_argv(8866)
    assert "--port=8866" in argv and "--Voila.ip=127.0.0.1" in argv and "--no-browser" in argv
    assert "--VoilaConfiguration.strip_sources=True" in argv


def test_app_build_serves_the_shipped_model_with_its_data(pretrained):
    ex = app.make_explorer()
    assert ex.threshold == pytest.approx(pretrained[1])
    assert ex.nearest_posture is not None and len(ex.nearest_posture.postures) == 8000
    assert ex.test_scores is not None
    w = app.build()
    assert "bi-explorer" in w._dom_classes and "built in" not in w.explorer.ui.status.value


def test_a_typed_angle_is_a_number_in_the_joints_range_and_a_comma_is_a_decimal_point():
    assert parse_angle("0.5", "RShoulderPitch") == 0.5
    assert parse_angle(" -0,25 ", "RShoulderPitch") == -0.25
    assert parse_angle("\u22120.3", "RShoulderPitch") == pytest.approx(-0.3)  # a typographic minus
    lo, hi = ARM.joint_ranges[0]
    assert parse_angle(f"{lo}", ARM.joint_names[0]) == lo  # both ends are in range
    assert parse_angle(f"{hi}", ARM.joint_names[0]) == hi
    with pytest.raises(ValueError, match="“abc” is not a number: type an angle in radians"):
        parse_angle("abc", "RShoulderPitch")
    with pytest.raises(ValueError, match=r"9 rad is outside RShoulderPitch's range, -1\.00 to 1\.00 rad"):
        parse_angle("9", "RShoulderPitch")
    with pytest.raises(ValueError, match="not an angle"):
        parse_angle("nan", "RShoulderPitch")
    with pytest.raises(ValueError, match="there is no joint 'Knee'"):
        parse_angle("0", "Knee")
