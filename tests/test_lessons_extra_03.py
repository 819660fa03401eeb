"""Lesson 03's additions: the architecture diagram drawn from the model, the schedules and loss
figures, error histograms, and a run's predicted errors read half-way through training."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from matplotlib.text import Text

from bodyimage_lite import figures, inference, runs, schedules, training
from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.model import BodyImageNet, layer_table
from bodyimage_lite.runs import ModelFileError

matplotlib.use("Agg")


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(Text) if t.get_text()]


def _smallest_font(fig) -> float:
    return min(t.get_fontsize() for t in fig.findobj(Text) if t.get_text())


@pytest.mark.parametrize(
    "config",
    [ModelConfig(), ModelConfig(height=30, width=40, filters=8)],
    ids=["paper 60x80 32 filters", "30x40 8 filters"],
)
def test_architecture_figure_shows_every_layer_of_the_model(config):
    model = BodyImageNet(config)
    fig = figures.architecture_figure(model)
    text = "\n".join(_texts(fig))
    rows = layer_table(model)
    for row in rows:  # every layer's output shape and parameter count, read from the model itself
        assert "×".join(map(str, row["output"])) in text, row
        assert f"{row['params']:,} par." in text, row
    # the upsampling sizes of the "deconvolutions", the reshape, the input and the two outputs
    for row in rows:
        if ".deconv." in row["layer"]:
            assert "↑" + "×".join(map(str, row["input"][1:])) in text
    assert "×".join(map(str, model.seed_shape)) in text
    out = f"3×{config.height}×{config.width}"
    assert f"ŝ (image)\n{out}" in text and f"ê (error)\n{out}" in text
    total = sum(r["params"] for r in rows)
    assert f"{total:,} trainable parameters" in text
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_architecture_figure_of_the_paper_network_counts_162918():
    fig = figures.architecture_figure(BodyImageNet(ModelConfig()))
    text = "\n".join(_texts(fig))
    assert "162,918 trainable parameters" in text
    assert "trunk: 112,128 parameters" in text
    assert text.count("25,395 parameters") == 2  # one per branch
    matplotlib.pyplot.close(fig)


def test_schedules_figure_draws_the_kit_schedules():
    cfgs = {"paper": profile("paper"), "quick": profile("quick")}
    fig = figures.schedules_figure(cfgs)
    lr_ax, alpha_ax = fig.axes[:2]
    for line, cfg in zip(lr_ax.get_lines(), cfgs.values()):
        its, lrs = line.get_data()
        assert its[0] == 0 and its[-1] == cfg.iterations - 1
        assert np.allclose(lrs, [schedules.lr_at(cfg, int(i)) for i in its])
    for line, cfg in zip(alpha_ax.get_lines(), cfgs.values()):
        its, alphas = line.get_data()
        assert np.allclose(alphas, [schedules.alpha_at(cfg, int(i)) for i in its])
    text = "\n".join(_texts(fig))
    assert "paper: 50,000 × 100 = 5 M images" in text
    assert "quick: 11,000 × 32 = 0.35 M images" in text
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_losses_figure_smooths_and_copes_with_a_short_history():
    it = np.arange(10, 1010, 10, dtype=float)
    rng = np.random.default_rng(0)
    alpha = np.minimum(1, it / 500)
    history = np.c_[
        it, rng.random(100), 0.2 + 0.01 * rng.random(100), 0.1 + rng.random(100) * 0.01, it, alpha
    ]
    fig = figures.losses_figure(history, title="a run", window=10)
    rec_ax = fig.axes[0]
    raw, smooth = rec_ax.get_lines()
    assert np.allclose(raw.get_ydata(), history[:, 2])
    assert np.allclose(smooth.get_ydata(), np.convolve(history[:, 2], np.ones(10) / 10, "valid"))
    assert "running mean over 10 rows" in "\n".join(_texts(fig))
    matplotlib.pyplot.close(fig)
    short = figures.losses_figure(history[:3], window=25)  # fewer rows than the window
    assert "running mean over 3 rows" in "\n".join(_texts(short))
    matplotlib.pyplot.close(short)


def test_error_histograms_figure_reports_the_share_below_the_paper_threshold():
    errors = {"a": np.array([0.01, 0.02, 0.2, 0.3]), "b": np.full((2, 3), 0.1)}
    fig = figures.error_histograms_figure(errors)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["a\n50.0 % of ê ≤ 0.056", "b\n0.0 % of ê ≤ 0.056"]
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_run_errors_reads_a_run_half_way_and_at_the_end(tmp_path, small_dataset):
    cfg = profile("ci", iterations=20, checkpoint_every=10)
    run = tmp_path / "run"
    motor = small_dataset.motor[:5]
    with pytest.raises(ModelFileError, match=r"neither checkpoint.pt nor model.pt"):
        inference.run_errors(run, motor)
    half = training.train(small_dataset, run, cfg, until=10, progress=False)
    assert not half.finished and half.iteration == 10
    e_half = inference.run_errors(run, motor)
    assert e_half.shape == (5, *small_dataset.size, 3) and e_half.dtype == np.float32 and (e_half >= 0).all()
    done = training.train(small_dataset, run, cfg, resume=True, progress=False)
    assert done.finished
    model, _ = runs.load_model(done.model_file)
    assert np.allclose(inference.run_errors(run, motor), inference.predict(model, motor)[1], atol=1e-6)
    assert not np.allclose(e_half, inference.predict(model, motor)[1])  # 10 more iterations changed it
