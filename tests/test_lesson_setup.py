"""The lessons' helpers: small data sets generated once and reused; analyses the notebooks show."""

import json
import shutil

import numpy as np
import pytest

from bodyimage_lite import figures, lesson_setup, runs, scenarios


@pytest.fixture
def tiny_sizes(monkeypatch):
    monkeypatch.setattr(lesson_setup, "FAST_SIZES", (12, 6))


def test_fast_data_are_generated_then_reused(tmp_path, tiny_sizes, capsys):
    train, test = lesson_setup.lesson_data(fast=True, cache_dir=tmp_path, progress=False)
    first = capsys.readouterr().out
    assert "generated now" in first and str(tmp_path) in first
    assert (len(train), len(test)) == (12, 6)
    assert train.meta["seed"] == 0 and test.meta["seed"] == 1
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["test_n6_seed1.npz", "train_n12_seed0.npz"]
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()}

    train2, test2 = lesson_setup.lesson_data(fast=True, cache_dir=tmp_path, progress=False)
    assert "reused" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == stamps  # not written again
    assert np.array_equal(train2.images, train.images) and np.array_equal(test2.motor, test.motor)


def test_sets_of_another_size_are_their_own(tmp_path, tiny_sizes, monkeypatch, capsys):
    monkeypatch.setattr(lesson_setup, "SIZED_SIZES", (10, 5))
    train, test = lesson_setup.lesson_data(fast=False, cache_dir=tmp_path, progress=False, size="30x40")
    assert "of 30x40" in capsys.readouterr().out
    assert train.images.shape == (10, 30, 40, 3) and len(test) == 5 and test.meta["seed"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "test_n5_seed1_30x40.npz",
        "train_n10_seed0_30x40.npz",
    ]


def test_a_broken_cache_file_is_made_again(tmp_path, tiny_sizes, capsys):
    (tmp_path / "train_n12_seed0.npz").write_bytes(b"not a zip")
    train, _ = lesson_setup.lesson_data(fast=True, cache_dir=tmp_path, progress=False)
    assert len(train) == 12
    assert "generated now" in capsys.readouterr().out


def test_a_scenario_set_of_another_geometry_is_made_again(tmp_path, tiny_sizes, monkeypatch, capsys):
    _model, _, tool = lesson_setup.scenario_lesson("tool", fast=True, cache_dir=tmp_path, progress=False)
    assert (
        tool.meta["scenario_params"]["tool_radius"] == scenarios.TOOL_RADIUS
        and "made" in capsys.readouterr().out
    )
    lesson_setup.scenario_lesson("tool", fast=True, cache_dir=tmp_path, progress=False)
    assert "reused" in capsys.readouterr().out
    # the stick changes (as it did from 1.2 to 2.5 cm): the cached set is stale and made again
    monkeypatch.setattr(scenarios.ToolScenario, "params", {"tool_length": 0.25, "tool_radius": 0.03})
    lesson_setup.scenario_lesson("tool", fast=True, cache_dir=tmp_path, progress=False)
    assert "made" in capsys.readouterr().out


def test_fast_follows_the_environment(monkeypatch):
    monkeypatch.setenv("BODYIMAGE_FAST", "1")
    assert lesson_setup.is_fast()
    monkeypatch.setenv("BODYIMAGE_FAST", "0")
    assert not lesson_setup.is_fast()


@pytest.fixture(scope="module")
def ci_run(tmp_path_factory, small_dataset):
    """One 'ci' lesson model, trained once for this module."""
    run = tmp_path_factory.mktemp("lesson_run") / "run"
    return run, lesson_setup.lesson_model(
        small_dataset, fast=True, run_dir=run, prefer_pretrained=False, progress=False
    )


def test_lesson_model_trains_once_then_reuses(ci_run, small_dataset):
    run, lm = ci_run
    _model, T, source = lm
    assert "trained now" in source and "ci" in source
    assert np.isfinite(T) and T >= 0
    assert (run / "lesson_threshold.json").exists() or lm.threshold_record.get("threshold") is not None
    stamp = (run / "model.pt").stat().st_mtime_ns
    again = lesson_setup.lesson_model(
        small_dataset, fast=True, run_dir=run, prefer_pretrained=False, progress=False
    )
    assert "reused" in again.source and again.threshold == T
    assert (run / "model.pt").stat().st_mtime_ns == stamp


def test_lesson_model_prefers_the_pretrained_model_and_its_threshold(
    tmp_path, small_dataset, ci_run, monkeypatch, capsys
):
    trained = ci_run[1]
    shipped = tmp_path / "pretrained"
    shipped.mkdir()
    shutil.copy(trained.model_file, shipped / "model.pt")
    (shipped / "threshold.json").write_text(json.dumps({"threshold": 0.07, "method": "gmm"}))
    monkeypatch.setattr(runs, "PRETRAINED", shipped)
    capsys.readouterr()
    _model, T, source = lesson_setup.lesson_model(small_dataset, fast=True, run_dir=tmp_path / "unused")
    assert T == 0.07 and "pretrained" in source and "pretrained" in capsys.readouterr().out
    assert not (tmp_path / "unused").exists()  # nothing was trained
    (shipped / "threshold.json").unlink()  # no stored threshold: fitted from the training motor states
    _, T2, _ = lesson_setup.lesson_model(small_dataset, fast=True)
    assert np.isfinite(T2) and T2 >= 0
    assert not (shipped / "lesson_threshold.json").exists()  # the shipped folder is never written to


def test_the_tool_models_training_stages_are_read_in_order_from_the_shipped_files():
    stages = lesson_setup.training_stages("tool")
    assert [r["stage"] for r in stages][-1] == "final" and len(stages) >= 2
    images = [r["images"] for r in stages]
    assert images == sorted(images) and images[0] == 11_000 * 32  # quick32, the quick profile then, first
    final = json.loads((runs.PRETRAINED / "scenarios/tool/validation/metrics.json").read_text())
    assert stages[-1]["object_share"] == final["objects"]["tool"]["share_in_body_mask"]
    assert stages[-1]["mask_match"] == final["mask_match"]["mean"]
    assert stages[-1]["object_share"] > stages[0]["object_share"]  # longer training took in more of the stick
    fig = figures.training_stages_figure(stages, "stick")
    assert len(fig.axes[0].lines) == 2
    assert lesson_setup.training_stages("distractor") == []  # no stages scored on a validation set
    with pytest.raises(FileNotFoundError, match="no shipped model of the 'juggling' scenario"):
        lesson_setup.training_stages("juggling")
