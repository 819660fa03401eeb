"""evaluate, predict and reproduce, as a user runs them, with the shipped pretrained model."""

import dataclasses
import json
import pathlib
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from bodyimage_lite import config, report
from bodyimage_lite.config import profile
from bodyimage_lite.dataset import load_dataset
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.report import results_table, write_report
from bodyimage_lite.runs import ModelFileError, load_threshold, model_path, recorded_path
from bodyimage_lite.training import train

CLI = [sys.executable, "-m", "bodyimage_lite.cli"]


def test_pretrained_model_is_shipped_with_its_threshold_and_metrics():
    path = model_path("pretrained")
    record = load_threshold(path)
    assert record["threshold"] is not None and 0 < record["threshold"] < 0.3
    metrics = json.loads((path.parent / "metrics.json").read_text())
    assert metrics["n_test"] == 2000 and metrics["mask_match"]["mean"] > 0.5
    # committed records name the model inside the repository, not the folder of the machine that made them
    decomposition = json.loads((path.parent / "decomposition" / "decomposition.json").read_text())
    for record in (metrics, decomposition):
        assert record["model"] == "data/pretrained/model.pt"


def test_records_store_paths_relative_to_where_they_were_made(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert recorded_path(tmp_path / "runs" / "a" / "model.pt") == str(Path("runs") / "a" / "model.pt")
    assert recorded_path("runs/a/model.pt") == "runs/a/model.pt"  # already relative: as given
    elsewhere = tmp_path.parent / "elsewhere" / "model.pt"
    assert recorded_path(elsewhere) == str(elsewhere)  # outside the working directory: absolute


def test_evaluate_writes_metrics_and_figures(small_dataset, tmp_path):
    metrics = evaluate("pretrained", small_dataset, small_dataset, out=tmp_path, progress=False)
    assert set(metrics["by_method"]) == {"gmm", "gmm-log"}
    assert 0.3 < metrics["mask_match"]["mean"] <= 1 and 0.8 < metrics["appearance_match"]["mean"] <= 1
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["mask_match"] == metrics["mask_match"]
    for fig in ("fig4_results", "fig5_histogram", "fig6_evaluation", "fig7_sweep"):
        assert (tmp_path / "figures" / f"{fig}.png").stat().st_size > 10_000
    per = np.load(tmp_path / "per_sample_metrics.npz")
    assert per["mask_match"].shape == (len(small_dataset),)
    table = results_table(metrics)
    assert "88.8" in table and "paper" in table


def test_the_report_names_the_cpu_that_trained(small_dataset, tmp_path):
    cfg = profile("ci")
    train(small_dataset, tmp_path / "run", cfg, progress=False)
    # the tiny run has no body mode: the report's table comes from the shipped model's scores
    metrics = evaluate(
        "pretrained", small_dataset, small_dataset, out=tmp_path / "scores", figures=False, progress=False
    )
    env = json.loads((tmp_path / "run" / "environment.json").read_text())
    text = write_report(tmp_path / "run", metrics, cfg, 60.0, "ci").read_text()
    assert f"cpu ({env['cpu']['model']}: " in text and env["precision"] in text
    assert "batch 8, 8 filters (the paper: 32), LR" in text  # a deviation from the paper's width says so
    paper_wide = write_report(tmp_path / "run", metrics, profile("ci", filters=32), 60.0, "ci").read_text()
    assert "batch 8, 32 filters, LR" in paper_wide


def test_predict_cli_and_its_errors(tmp_path):
    angles = np.array([[0.0, -0.5, 0.5, 0.0], [1.0, -1.0, 1.0, -1.0]])
    np.save(tmp_path / "m.npy", angles)
    r = subprocess.run(
        CLI + ["predict", "--motor", str(tmp_path / "m.npy"), "--out", str(tmp_path / "p.npz")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    with np.load(tmp_path / "p.npz") as z:
        assert z["s_hat"].shape == z["e_hat"].shape == (2, 60, 80, 3)
        assert z["mask"].dtype == bool and 0 < float(z["threshold"]) < 0.3
        np.testing.assert_array_equal(z["mask"], z["e_hat"] <= z["threshold"])
    np.save(tmp_path / "bad.npy", np.array([[0.0, 0.5, 0.5, 0.0]]))
    np.save(tmp_path / "shape.npy", np.zeros((3, 5)))
    (tmp_path / "junk.npy").write_text("hello")
    for motor, words in (
        ("bad.npy", "RShoulderRoll = 0.5 rad is outside"),
        ("shape.npy", "shape (3, 5)"),
        ("junk.npy", "not a readable .npy"),
        ("missing.npy", "does not exist"),
    ):
        r = subprocess.run(
            CLI + ["predict", "--motor", str(tmp_path / motor), "--out", str(tmp_path / "q.npz")],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, (motor, r.stderr)
    assert not (tmp_path / "q.npz").exists()


def test_unknown_model_names_are_explained(tmp_path):
    with pytest.raises(ModelFileError, match="give a run folder"):
        model_path(tmp_path / "nothing")


def test_train_evaluate_cli_on_the_ci_profile(small_dataset_path, tmp_path):
    run = tmp_path / "run"
    r = subprocess.run(
        CLI + ["train", "--data", str(small_dataset_path), "--out", str(run), "--profile", "ci"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert (run / "model.pt").exists() and (run / "threshold.json").exists()
    r = subprocess.run(
        CLI + ["train", "--data", str(small_dataset_path), "--out", str(run), "--profile", "ci"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "already holds a run, finished" in r.stderr
    r = subprocess.run(
        CLI + ["train", "--data", str(small_dataset_path), "--out", str(run), "--profile", "ci", "--resume"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "nothing to resume" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run(
        CLI
        + [
            "evaluate",
            "--run",
            str(run),
            "--test",
            str(tmp_path / "none.npz"),
            "--train",
            str(small_dataset_path),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "does not exist" in r.stderr and "bodyimage generate" in r.stderr
    # A 30-iteration model has no body mode: refused with the reason, or scored at the crossing, flagged.
    base = CLI + [
        "evaluate",
        "--run",
        str(run),
        "--test",
        str(small_dataset_path),
        "--train",
        str(small_dataset_path),
    ]
    r = subprocess.run(base, capture_output=True, text=True)
    assert r.returncode == 2 and "no body mode" in r.stderr and "Train longer" in r.stderr
    r = subprocess.run(base + ["--allow-no-body-mode"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "**no body mode**" in r.stdout
    assert json.loads((run / "metrics.json").read_text())["threshold_reason"].startswith("no body mode")


def test_a_file_that_is_not_a_model_is_refused_without_unpickling(tmp_path):
    torch.save({"x": pathlib.PurePosixPath("a")}, tmp_path / "junk.pt")  # a class weights_only refuses
    np.save(tmp_path / "m.npy", np.zeros((1, 4)) + [0, -0.5, 0.5, 0])
    r = subprocess.run(
        CLI
        + [
            "predict",
            "--model",
            str(tmp_path / "junk.pt"),
            "--motor",
            str(tmp_path / "m.npy"),
            "--out",
            str(tmp_path / "p.npz"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "not a bodyimage_lite model file" in r.stderr
    assert "weights_only" not in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "p.npz").exists()


def test_library_errors_get_their_flag_on_the_command_line(small_dataset_path, tmp_path):
    r = subprocess.run(
        CLI
        + [
            "train",
            "--data",
            str(small_dataset_path),
            "--out",
            str(tmp_path / "r"),
            "--profile",
            "ci",
            "--filters",
            "6",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "multiple of 4" in r.stderr and "(command line: --filters)" in r.stderr


def test_a_run_still_training_is_evaluated_from_its_checkpoint(small_dataset, tmp_path):
    """Half-way through a run (checkpoint.pt, no model.pt) evaluate scores the checkpoint's weights,
    and says which iteration: at LR 0 from the pretrained weights, exactly the pretrained scores."""
    still = profile("ci", filters=32, lr_start=0.0, lr_end=0.0, start_from="pretrained", iterations=20)
    result = train(small_dataset, tmp_path / "run", still, progress=False, until=5)
    assert not result.finished and not (tmp_path / "run" / "model.pt").exists()
    half = evaluate(
        tmp_path / "run", small_dataset, small_dataset, out=tmp_path / "half", figures=False, progress=False
    )
    ref = evaluate(
        "pretrained", small_dataset, small_dataset, out=tmp_path / "ref", figures=False, progress=False
    )
    assert half["training"] == {"checkpoint_iteration": 5}
    assert half["mask_match"] == ref["mask_match"] and half["appearance_match"] == ref["appearance_match"]


def test_reproduce_says_how_long_training_will_take_before_it_trains(
    small_dataset_path, tmp_path, capsys, monkeypatch
):
    data = tmp_path / "data"
    data.mkdir()
    for name in ("train", "test"):  # the session's small set stands in for both
        shutil.copy(small_dataset_path, data / f"pepper_{name}.npz")
    monkeypatch.setattr(report, "ensure_dataset", lambda path, n, seed, **kw: load_dataset(path))

    class Evaluated(Exception):
        pass

    def stop(*args, **kw):  # the "ci" profile's 30 iterations have no body mode to evaluate
        raise Evaluated

    monkeypatch.setattr(report, "evaluate", stop)
    with pytest.raises(Evaluated):
        report.reproduce("ci", data, tmp_path / "runs", n_train=48, n_test=48, workers=1)
    said = capsys.readouterr().out
    assert "[2/4] training the 'ci' profile: 30 iterations of 8" in said
    line = next(s for s in said.splitlines() if "expected: about" in s)
    assert " min on this machine (" in line and "images/s in a 10 s warm-up" in line
    assert (tmp_path / "runs" / "ci" / "model.pt").exists()
    with pytest.raises(Evaluated):  # trained: no warm-up, no training
        report.reproduce("ci", data, tmp_path / "runs", n_train=48, n_test=48)
    again = capsys.readouterr().out
    assert "is already trained; using it" in again and "expected: about" not in again
    # the profile changed since (a kit update): the old run is named, not reported as the new profile's
    monkeypatch.setitem(config.PROFILES, "ci", dataclasses.replace(config.PROFILES["ci"], filters=4))
    with pytest.raises(config.SettingError, match=r"other settings than the 'ci' profile's \(in filters\)"):
        report.reproduce("ci", data, tmp_path / "runs", n_train=48, n_test=48)
    assert (tmp_path / "runs" / "ci" / "model.pt").exists()  # left as it was
