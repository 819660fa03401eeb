"""The ablation command's machinery, on a tiny budget (real data, real training)."""

from bodyimage_lite.experiments import ablation


def test_ablation_writes_a_table_and_continues_where_it_stopped(tmp_path, monkeypatch):
    variants = (ablation.VARIANTS[0], ablation.Variant("Glorot init", "glorot", train={"init": "glorot"}))
    monkeypatch.setattr(ablation, "VARIANTS", variants)
    kw = dict(
        out=tmp_path / "abl", iterations=12, data_dir=tmp_path / "data", n_train=24, n_test=12, workers=1
    )
    results = ablation.run_ablation(**kw)
    assert list(results["rows"]) == ["default", "Glorot init"]
    table = (tmp_path / "abl" / "ablation.md").read_text()
    assert "| default |" in table and "| Glorot init |" in table and "12 iterations of 32" in table
    # A 12-iteration model has no body mode yet: the row says so rather than inventing a number.
    assert all("failed" in r or 0 <= r["kit"]["mask_match"]["mean"] <= 1 for r in results["rows"].values())
    stamp = (tmp_path / "abl" / "default" / "model.pt").stat().st_mtime_ns
    ablation.run_ablation(**kw)  # nothing is retrained
    assert (tmp_path / "abl" / "default" / "model.pt").stat().st_mtime_ns == stamp
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == [
        "test_default_n12.npz",
        "train_default_n24.npz",
    ]
