"""The ablation is a sweep: variants x seeds, scored on validation (real data, real training)."""

import json

import pytest

from bodyimage_lite.config import SettingError
from bodyimage_lite.experiments import ablation


def test_ablation_is_a_sweep_with_seeds(tmp_path, monkeypatch):
    variants = (ablation.VARIANTS[0], ablation.Variant("Glorot init", "glorot", train={"init": "glorot"}))
    monkeypatch.setattr(ablation, "VARIANTS", variants)
    kw = dict(iterations=12, seeds=2, data_dir=tmp_path / "data", n_train=24, n_val=12, workers=2)
    results = ablation.run_ablation(tmp_path / "abl", progress=False, **kw)
    assert list(results["rows"]) == ["default", "Glorot init"]
    stamp = (tmp_path / "abl" / "default" / "seed1" / "model.pt").stat().st_mtime_ns
    assert ablation.run_ablation(tmp_path / "abl", progress=False, **kw) == results  # nothing redone
    assert (tmp_path / "abl" / "default" / "seed1" / "model.pt").stat().st_mtime_ns == stamp
    assert all(len(r["runs"]) == 2 for r in results["rows"].values())
    # every variant changes one thing of the experiments' base, the paper's 32 filters included
    config = json.loads((tmp_path / "abl" / "default" / "seed1" / "config.json").read_text())
    assert config["train"]["filters"] == 32 and config["train"]["batch_size"] == 32
    table = (tmp_path / "abl" / "ablation.md").read_text()
    assert "| default |" in table and "| Glorot init |" in table and "2 training seed(s)" in table
    # A 12-iteration model has no body mode yet: the row says so rather than inventing a number.
    for r in results["rows"].values():
        assert r["no_body_mode"] + r["mask_match"]["n"] == 2
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == [
        "train_default_n24.npz",
        "val_default_n12.npz",
    ]
    with pytest.raises(SettingError, match="unknown variant"):
        ablation.run_ablation(tmp_path / "abl", only=["photos"], **kw)
