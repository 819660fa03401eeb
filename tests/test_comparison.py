"""`bodyimage compare`: paired differences between evaluations of the same samples."""

import json
import subprocess
import sys

import numpy as np
import pytest

from bodyimage_lite.config import SettingError
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.experiments.comparison import compare, paired_difference, run_comparison


def _evaluation(folder, mask, appearance, arm_share, model="runs/x/model.pt", **record):
    """An evaluation folder as `bodyimage evaluate --out` leaves it (a fixture: known scores)."""
    folder.mkdir(parents=True)
    meta = {"model": model, "test_set": "data/pepper_val.npz", "protocol": "kit", "threshold": 0.09, **record}
    (folder / "metrics.json").write_text(json.dumps(meta))
    np.savez(
        folder / "per_sample_metrics.npz",
        mask_match=np.asarray(mask, float),
        appearance_match=np.asarray(appearance, float),
        arm_share=np.asarray(arm_share, float),
    )
    return folder


def test_the_paired_difference_has_a_known_answer():
    # differences 0.1 and 0.3: mean 0.2, standard deviation 0.1414, standard error 0.1
    r = paired_difference([0.6, 0.8], [0.5, 0.5])
    assert r["mean"] == pytest.approx(0.2) and r["se"] == pytest.approx(0.1) and r["n"] == 2
    with pytest.raises(ValueError, match="2 or more"):
        paired_difference([0.5], [0.4])


def test_compare_pairs_samples_and_names_checkpoint_looks(tmp_path):
    share = [0.0, 0.1, 0.2, 0.05]
    base = _evaluation(
        tmp_path / "base",
        [0.5, 0.6, 0.7, 0.8],
        [0.9] * 4,
        share,
        model="data/pretrained/model.pt",
        training={"iterations": 20000, "train_config": {"iterations": 20000, "batch_size": 32}},
    )
    cand = _evaluation(
        tmp_path / "cand",
        [0.6, 0.7, 0.8, 0.9],  # better by exactly 0.1 on every sample: standard error 0
        [0.9, 0.8, 0.9, 0.8],
        share,
        model="runs/paper5m/checkpoint.pt",
        training={"checkpoint_iteration": 30000},
    )
    result = run_comparison(base, [cand], out=tmp_path / "out")
    row = result["candidates"][0]
    assert (
        row["label"] == "paper5m, iteration 30,000"
        and result["baseline"]["label"] == "pretrained, 20,000 x 32"
    )
    assert row["paired"]["mask_match"]["mean"] == pytest.approx(0.1)
    assert row["paired"]["mask_match"]["se"] == pytest.approx(0.0, abs=1e-12)
    assert row["paired"]["appearance_match"]["mean"] == pytest.approx(-0.05)
    table = (tmp_path / "out" / "comparison.md").read_text()
    assert "| paper5m, iteration 30,000 | 0.090 | 75.0 % | +10.00 ± 0.00 |" in table
    assert (tmp_path / "out" / "comparison.png").stat().st_size > 5_000
    assert json.loads((tmp_path / "out" / "comparison.json").read_text())["n"] == 4


def test_evaluations_of_other_samples_or_protocols_are_refused(tmp_path):
    base = _evaluation(tmp_path / "base", [0.5, 0.6], [0.9, 0.9], [0.0, 0.1])
    other = _evaluation(tmp_path / "other", [0.5, 0.6], [0.9, 0.9], [0.0, 0.2])
    with pytest.raises(SettingError, match="other samples"):
        compare(base, [other])
    authors = _evaluation(tmp_path / "authors", [0.5, 0.6], [0.9, 0.9], [0.0, 0.1], protocol="authors")
    with pytest.raises(SettingError, match="same --protocol"):
        compare(base, [authors])
    with pytest.raises(SettingError, match="holds no evaluation"):
        compare(base, [tmp_path / "missing"])
    with pytest.raises(SettingError, match="at least one candidate"):
        compare(base, [])


def test_two_evaluations_of_one_model_differ_by_nothing(small_dataset, tmp_path):
    for name in ("a", "b"):
        evaluate(
            "pretrained", small_dataset, small_dataset, out=tmp_path / name, figures=False, progress=False
        )
    row = compare(tmp_path / "a", [tmp_path / "b"])["candidates"][0]
    assert row["paired"]["mask_match"] == {"mean": 0.0, "se": 0.0, "n": len(small_dataset)}


def test_the_command_line_prints_the_table_and_explains_errors(tmp_path):
    base = _evaluation(tmp_path / "base", [0.5, 0.6], [0.9, 0.9], [0.0, 0.1])
    cand = _evaluation(tmp_path / "cand", [0.7, 0.6], [0.9, 0.9], [0.0, 0.1])
    cli = [sys.executable, "-m", "bodyimage_lite.cli", "compare"]
    ok = subprocess.run([*cli, str(base), str(cand)], capture_output=True, text=True)
    assert ok.returncode == 0 and "+10.00 ± 10.00" in ok.stdout
    bad = subprocess.run([*cli, str(base), str(tmp_path / "nowhere")], capture_output=True, text=True)
    assert bad.returncode == 2 and "holds no evaluation" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "nowhere").exists()
