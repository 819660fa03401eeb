"""Checkpoints that survive damage: the previous one kept beside the newest, one rule for every reader."""

from __future__ import annotations

import os

import pytest
import torch

from bodyimage_lite import cli
from bodyimage_lite.config import profile
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.runs import (
    CHECKPOINT,
    DAMAGED_CHECKPOINT,
    PREVIOUS_CHECKPOINT,
    CheckpointError,
    latest_model,
    load_checkpoint_model,
)
from bodyimage_lite.training import train

CFG = profile("ci")  # 30 iterations of 8, a checkpoint every 10
DAMAGES = ("truncated", "overwritten", "other settings")


@pytest.fixture(scope="module")
def whole(small_dataset, tmp_path_factory):
    """The final weights of the same run trained without a stop."""
    result = train(small_dataset, tmp_path_factory.mktemp("whole") / "run", CFG, progress=False)
    return torch.load(result.model_file, weights_only=True)["state_dict"]


def stopped(small_dataset, folder):
    """A run stopped at iteration 20: its checkpoint.pt is at 20, checkpoint.previous.pt at 10."""
    train(small_dataset, folder, CFG, progress=False, until=20)
    return folder


def damage(path, how: str) -> None:
    """Damage a checkpoint as a failed copy, a full disk or a mix-up of folders would."""
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "overwritten":
        path.write_bytes(os.urandom(len(data)))
    else:  # a whole checkpoint, but of a run of other settings
        ck = torch.load(path, weights_only=True)
        torch.save({**ck, "train_config": {**ck["train_config"], "batch_size": 3}}, path)


def weights(model_file):
    return torch.load(model_file, weights_only=True)["state_dict"]


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_each_save_keeps_the_one_before(small_dataset, tmp_path):
    run = stopped(small_dataset, tmp_path / "run")
    assert torch.load(run / CHECKPOINT, weights_only=True)["iteration"] == 20
    assert torch.load(run / PREVIOUS_CHECKPOINT, weights_only=True)["iteration"] == 10
    assert not [p.name for p in run.iterdir() if ".partial" in p.name]  # nothing half-written left


@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_newest_resumes_from_the_previous_exactly(small_dataset, tmp_path, whole, how, capsys):
    run = stopped(small_dataset, tmp_path / "run")
    damage(run / CHECKPOINT, how)
    capsys.readouterr()
    result = train(small_dataset, run, CFG, resume=True, progress=False)
    notes = [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]
    assert len(notes) == 1 and CHECKPOINT in notes[0] and PREVIOUS_CHECKPOINT in notes[0]
    assert "iteration 10" in notes[0]
    assert_same(weights(result.model_file), whole)  # the same run as one never stopped
    assert (run / DAMAGED_CHECKPOINT).exists()  # set aside, not kept as the next "previous"
    assert torch.load(run / PREVIOUS_CHECKPOINT, weights_only=True)["iteration"] == 20


@pytest.mark.parametrize("how", DAMAGES[:2])
def test_a_damaged_previous_does_not_matter_while_the_newest_is_whole(
    small_dataset, tmp_path, whole, how, capsys
):
    run = stopped(small_dataset, tmp_path / "run")
    damage(run / PREVIOUS_CHECKPOINT, how)
    capsys.readouterr()
    result = train(small_dataset, run, CFG, resume=True, progress=False)
    assert "note:" not in capsys.readouterr().out
    assert_same(weights(result.model_file), whole)


@pytest.mark.parametrize("how", DAMAGES)
def test_two_damaged_checkpoints_give_one_message_and_change_nothing(
    small_dataset, small_dataset_path, tmp_path, how, capsys
):
    run = stopped(small_dataset, tmp_path / "run")
    damage(run / CHECKPOINT, how)
    damage(run / PREVIOUS_CHECKPOINT, "truncated")
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    with pytest.raises(CheckpointError, match=r"no checkpoint of .* can be used") as e:
        train(small_dataset, run, CFG, resume=True, progress=False)
    assert str(run / CHECKPOINT) in str(e.value) and str(run / PREVIOUS_CHECKPOINT) in str(e.value)
    assert "copy it again" in str(e.value) and "afresh" in str(e.value)
    assert before == {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    argv = ["train", "--data", str(small_dataset_path), "--out", str(run), "--profile", "ci", "--resume"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no checkpoint of") and "(command line: --resume)" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_without_hard_links_the_previous_is_still_kept(small_dataset, tmp_path, whole, monkeypatch, capsys):
    """Some network drives have no hard links: the newest is renamed to the previous instead, and a
    save cut off between the two renames (only the previous there) still resumes, exactly."""

    def no_links(*args):
        raise OSError("hard links are not supported here")

    monkeypatch.setattr(os, "link", no_links)
    run = stopped(small_dataset, tmp_path / "run")
    assert torch.load(run / PREVIOUS_CHECKPOINT, weights_only=True)["iteration"] == 10
    (run / CHECKPOINT).unlink()  # as a save cut off after the first rename leaves the folder
    capsys.readouterr()
    result = train(small_dataset, run, CFG, resume=True, progress=False)
    assert f"{CHECKPOINT} is missing; using {PREVIOUS_CHECKPOINT}" in capsys.readouterr().out
    assert_same(weights(result.model_file), whole)


def test_a_single_checkpoint_of_an_older_run_resumes_as_before(small_dataset, tmp_path, whole, capsys):
    """A folder made before the previous checkpoint was kept: checkpoint.pt alone."""
    run = stopped(small_dataset, tmp_path / "run")
    (run / PREVIOUS_CHECKPOINT).unlink()
    capsys.readouterr()
    result = train(small_dataset, run, CFG, resume=True, progress=False)
    assert "note:" not in capsys.readouterr().out
    assert_same(weights(result.model_file), whole)
    again = stopped(small_dataset, tmp_path / "again")
    (again / PREVIOUS_CHECKPOINT).unlink()
    damage(again / CHECKPOINT, "truncated")
    with pytest.raises(CheckpointError, match="there is no previous checkpoint beside it"):
        train(small_dataset, again, CFG, resume=True, progress=False)


def test_every_reader_of_checkpoints_follows_the_same_rule(small_dataset, tmp_path):
    """The latest weights, the sweep's curve points and evaluate half-way all fall back alike."""
    still = profile("ci", filters=32, lr_start=0.0, lr_end=0.0, start_from="pretrained", checkpoint_every=5)
    run = tmp_path / "run"
    train(small_dataset, run, still, progress=False, until=10)
    previous = torch.load(run / PREVIOUS_CHECKPOINT, weights_only=True)["model"]
    damage(run / CHECKPOINT, "truncated")
    before = (run / CHECKPOINT).read_bytes()
    model, iteration = load_checkpoint_model(run)
    assert iteration == 5
    assert_same({k: v for k, v in model.state_dict().items()}, previous)
    assert_same(latest_model(run).state_dict(), previous)
    metrics = evaluate(
        run, small_dataset, small_dataset, out=tmp_path / "half", figures=False, progress=False
    )
    assert metrics["training"] == {"checkpoint_iteration": 5}
    assert metrics["model"].endswith(PREVIOUS_CHECKPOINT)
    assert (run / CHECKPOINT).read_bytes() == before  # readers set nothing aside
    damage(run / PREVIOUS_CHECKPOINT, "overwritten")
    with pytest.raises(CheckpointError, match="cannot be read"):
        latest_model(run)
