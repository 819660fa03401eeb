"""A sweep of one joint scored against the true render (analysis.sweep_against_truth, lesson 06), and
the figures of a sweep, of the explorer's postures and of a posture beside its truth."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch

from bodyimage_lite import figures
from bodyimage_lite.analysis import sweep_against_truth
from bodyimage_lite.config import ARM, ModelConfig
from bodyimage_lite.dataset import synthesize
from bodyimage_lite.explorer import MotorExplorer
from bodyimage_lite.metrics import mask_match
from bodyimage_lite.model import BodyImageNet


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return BodyImageNet(ModelConfig(filters=8)).eval()


@pytest.fixture(scope="module")
def pitch_sweep():
    """RShoulderPitch from one end to the other: the arm is in view in the middle, out of it at +1."""
    motors = np.tile(ARM.denormalise(np.zeros(4)), (5, 1))
    motors[:, 0] = np.linspace(-1.0, 1.0, 5)
    return motors


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_sweep_against_truth_scores_each_posture_against_its_render(net, scene, pitch_sweep):
    r = sweep_against_truth(net, 0.1, scene, pitch_sweep)
    assert r["true_mask"].shape == (5, 60, 80) and r["pred_mask"].shape == (5, 60, 80, 3)
    assert r["s_hat"].shape == (5, 60, 80, 3) and r["clean"].dtype == np.uint8
    assert np.allclose(r["motor"], pitch_sweep)
    assert np.allclose(r["iou"], mask_match(r["pred_mask"], r["true_mask"]))
    assert np.allclose(r["true_fraction"], r["true_mask"].mean((1, 2)))
    assert np.allclose(r["pred_fraction"], r["pred_mask"].mean((1, 2, 3)))
    # the ground truth is the data set's: coverage >= 0.5 of the segmentation, area-averaged
    black = lambda rng: np.zeros((240, 320, 3), np.uint8)  # noqa: E731
    for i in (2, 4):
        s = synthesize(scene, black, pitch_sweep[i], np.random.default_rng(0))
        assert np.array_equal(r["true_mask"][i], s["coverage"] >= 0.5)
        assert np.array_equal(r["clean"][i], s["clean"])
    assert r["true_fraction"][2] > 0.05  # reference posture: the arm is in view
    assert r["true_fraction"][4] == 0  # shoulder pitched fully: out of view


def test_sweep_against_truth_edge_thresholds(net, scene, pitch_sweep):
    everything = sweep_against_truth(net, np.inf, scene, pitch_sweep)  # every component predicted body
    assert np.allclose(everything["iou"], everything["true_fraction"])
    assert np.all(everything["pred_fraction"] == 1)
    nothing = sweep_against_truth(net, -1.0, scene, pitch_sweep)  # none predicted
    visible = nothing["true_fraction"] > 0
    assert np.all(nothing["iou"][visible] == 0) and np.all(nothing["iou"][~visible] == 1)


def test_sweep_against_truth_refuses_a_size_the_model_does_not_predict(net, scene, pitch_sweep):
    with pytest.raises(ValueError, match="predicts 60x80 images, not 30x40"):
        sweep_against_truth(net, 0.1, scene, pitch_sweep, size=(30, 40))
    with pytest.raises(ValueError, match=r"RElbowRoll = 1.5 rad is outside"):
        sweep_against_truth(net, 0.1, scene, [[0.0, -0.5, 1.5, 0.0]])


def test_figures_of_the_sweep(net, scene, pitch_sweep):
    r = sweep_against_truth(net, 0.1, scene, pitch_sweep)
    other = pitch_sweep.copy()
    other[:, 0], other[:, 2] = 0.0, np.linspace(0, 1, 5)
    fig = figures.sweep_truth_figure(
        {"RShoulderPitch": r, "RElbowRoll": sweep_against_truth(net, 0.1, scene, other)}
    )
    assert len(fig.axes) == 4
    assert np.allclose(fig.axes[0].lines[0].get_xdata(), np.linspace(-1, 1, 5))
    render, _ = scene.render(pitch_sweep[2])
    fig = figures.posture_truth_figure(render, r["true_mask"][2], r["s_hat"][2], r["pred_mask"][2], "t")
    assert fig.axes[0].get_title() == "true render (240x320)" and len(fig.legends) == 1


def test_explorer_figure_shows_each_posture_and_puts_the_explorer_back(net):
    ex = MotorExplorer(net, 0.1)
    ex.set_joint("RElbowYaw", 0.3)
    before = ex.motor.copy()
    fig = figures.explorer_figure(ex.snapshot([[0.0, -0.5, 0.5, 0.0], [0.5, -0.2, 0.9, -0.5]]))
    assert len(fig.axes) == 8
    assert np.array_equal(ex.motor, before)
    assert fig.axes[4].get_ylabel().startswith("[+0.50, -0.20, +0.90, -0.50] rad")


def test_posture_truth_figure_zooms_on_a_small_arm():
    render = np.zeros((240, 320, 3), np.uint8)
    true = np.zeros((60, 80), bool)
    true[0:3, 76:80] = True  # a sliver in the top right corner
    pred = np.zeros((60, 80, 3), bool)
    pred[0:3, 77:80] = True
    s_hat = np.zeros((60, 80, 3), np.float32)
    fig = figures.posture_truth_figure(render, true, s_hat, pred, "t", zoom=True)
    shapes = [ax.images[0].get_array().shape[:2] for ax in fig.axes[:5]]
    assert shapes == [(120, 160)] + [(30, 40)] * 4  # half the height and width; the render x4
    assert "zoomed: rows 0-29, columns 40-79" in fig._suptitle.get_text()
    big = np.ones((60, 80), bool)  # a body filling the image: nothing to zoom
    fig = figures.posture_truth_figure(render, big, s_hat, pred, zoom=True)
    assert fig.axes[1].images[0].get_array().shape == (60, 80)
