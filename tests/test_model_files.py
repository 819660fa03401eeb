"""Opening a model and its T in one call, the latest weights of a run, and "same settings?": real files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from bodyimage_lite import numpy_net, runfiles, runs
from bodyimage_lite.config import ModelConfig, SettingError, profile
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.model import BodyImageNet
from bodyimage_lite.training import train, train_or_resume

CFG = profile("ci")  # 30 iterations of 8, a checkpoint every 10


def tiny_run(folder, threshold: dict | None = None):
    """A run folder holding a small network's model.pt (runs.save_model) and, given, its threshold.json."""
    torch.manual_seed(0)
    model = BodyImageNet(ModelConfig(filters=4))
    runs.save_model(model, folder / "model.pt", extra={"note": "tiny"})
    if threshold is not None:
        runs.write_json(folder / "threshold.json", threshold)
    return model


def test_a_model_opens_with_its_threshold_and_record(tmp_path):
    model = tiny_run(tmp_path, {"threshold": 0.07, "method": "gmm", "body_mode_ok": True})
    opened = runs.open_model(tmp_path)
    net, t, record = opened  # unpacks as the three things a reader needs
    assert t == 0.07 and isinstance(t, float) and record["method"] == "gmm"
    assert opened.model_file == tmp_path / "model.pt" and opened.extra == {"note": "tiny"}
    for k, v in model.state_dict().items():
        assert torch.equal(net.state_dict()[k], v), k
    assert runs.open_model(tmp_path / "model.pt").threshold == 0.07  # the file itself, the same


def test_a_missing_threshold_is_one_error_naming_the_file_and_the_command(tmp_path):
    tiny_run(tmp_path)
    with pytest.raises(runs.NoThresholdError) as e:
        runs.open_model(tmp_path)
    message = str(e.value)
    assert str(tmp_path / "threshold.json") in message and "is missing" in message
    assert f"bodyimage evaluate --run {tmp_path}" in message
    assert isinstance(e.value, SettingError) and isinstance(e.value, runs.ModelFileError)
    opened = runs.open_model(tmp_path, need_threshold=False)  # a reader that can go without T
    assert opened.threshold is None and opened.record is None


def test_a_record_of_no_body_mode_says_so_and_asks_for_longer_training(tmp_path):
    tiny_run(tmp_path, {"threshold": None, "method": "gmm", "error": "the GMM found no body mode"})
    with pytest.raises(
        runs.NoThresholdError, match=r"records none \(the GMM found no body mode\).*train it longer"
    ):
        runs.open_model(tmp_path)
    t, record = runs.stored_threshold(tmp_path / "model.pt", required=False)
    assert t is None and record["error"] == "the GMM found no body mode"


def test_the_torch_free_twin_follows_the_same_rule(tmp_path):
    tiny_run(tmp_path / "with", {"threshold": 0.05})
    tiny_run(tmp_path / "without")
    torch_free = runfiles.open_with(numpy_net.load, tmp_path / "with")
    assert isinstance(torch_free.model, numpy_net.NumpyNet)
    with_torch = runs.open_model(tmp_path / "with")
    assert (torch_free.threshold, torch_free.record) == (with_torch.threshold, with_torch.record)
    errors = []
    for opener in (runs.open_model, lambda name: runfiles.open_with(numpy_net.load, name)):
        with pytest.raises(runfiles.NoThresholdError) as e:
            opener(tmp_path / "without")
        errors.append(str(e.value))
    assert errors[0] == errors[1]
    assert runs.NoThresholdError is runfiles.NoThresholdError and runs.open_with is runfiles.open_with


def test_pretrained_opens_by_name():
    opened = runs.open_model("pretrained")
    assert opened.model_file == runs.PRETRAINED / "model.pt" and 0 < opened.threshold < 0.3


def test_the_latest_weights_are_the_checkpoint_until_the_model_is_written(small_dataset, tmp_path):
    run = tmp_path / "run"
    with pytest.raises(runs.ModelFileError):
        runs.latest_weights(tmp_path / "model.pt")  # no such file
    with pytest.raises(runs.ModelFileError, match=r"neither checkpoint\.pt nor model\.pt"):
        runs.latest_weights(run)  # a run folder not made yet
    run.mkdir()
    with pytest.raises(runs.ModelFileError, match=r"neither checkpoint\.pt nor model\.pt"):
        runs.latest_weights(run)
    train_or_resume(small_dataset, run, CFG, fit_threshold=False, progress=False, until=20)
    half = runs.latest_weights(run)
    assert half.path == run / "checkpoint.pt" and half.extra == {"checkpoint_iteration": 20}
    assert not runs.is_finished(run) and not (run / "threshold.json").exists()
    with pytest.raises(runs.ModelFileError, match="predicts 60x80 images but the data are 30x40"):
        runs.latest_weights(run, expect=ModelConfig(height=30, width=40))
    train_or_resume(small_dataset, run, CFG, fit_threshold=False, progress=False)  # resumed to the end
    done = runs.latest_weights(run)
    assert runs.is_finished(run) and done.path == run / "model.pt" and done.extra["iterations"] == 30
    assert (run / "checkpoint.pt").exists()  # still there, and not what a finished run is read from
    for k, v in done.model.state_dict().items():
        assert torch.equal(runs.latest_model(run).state_dict()[k], v), k
    with pytest.raises(runs.ModelFileError, match="predicts 60x80 images but the data are 30x40"):
        runs.latest_weights(run, expect=ModelConfig(height=30, width=40))


def test_same_settings_is_answered_once(small_dataset, tmp_path):
    stored = dataclasses.asdict(CFG)
    assert runs.changed_settings(stored, CFG) == []
    assert runs.changed_settings(stored, dataclasses.replace(CFG, iterations=40, seed=3)) == [
        "iterations",
        "seed",
    ]
    older = {k: v for k, v in stored.items() if k != "ema_decay"}  # a record made before ema_decay existed
    assert runs.changed_settings(older, CFG) == []  # read as its default
    assert runs.changed_settings(older, dataclasses.replace(CFG, ema_decay=0.99)) == ["ema_decay"]
    assert runs.run_settings_changed(tmp_path / "none", CFG) is None  # no run there
    run = tmp_path / "run"
    train(small_dataset, run, CFG, progress=False, until=10)
    assert runs.run_settings_changed(run, CFG) == []
    assert runs.run_settings_changed(run, dataclasses.replace(CFG, batch_size=4)) == ["batch_size"]
    with pytest.raises(SettingError, match=r"settings differ .* \(in batch_size\)"):
        train(small_dataset, run, dataclasses.replace(CFG, batch_size=4), resume=True, progress=False)


def test_evaluate_stores_the_t_of_a_model_that_had_none(small_dataset, tmp_path):
    tiny_run(tmp_path)
    metrics = evaluate(
        tmp_path, small_dataset, small_dataset, figures=False, progress=False, require_body_mode=False
    )
    opened = runs.open_model(tmp_path)  # what `bodyimage evaluate --run` made: the command the error names
    assert opened.threshold == pytest.approx(metrics["threshold"]) and np.isfinite(opened.threshold)
    runs.write_json(tmp_path / "threshold.json", {"threshold": 0.5, "method": "gmm"})
    evaluate(tmp_path, small_dataset, small_dataset, figures=False, progress=False, require_body_mode=False)
    assert runs.open_model(tmp_path).threshold == 0.5  # a stored T is never replaced
