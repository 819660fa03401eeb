"""The sample-efficiency experiment on a tiny budget (real data, real training), and its kNN estimate."""

import numpy as np
import pytest

from bodyimage_lite import babbling
from bodyimage_lite.config import SettingError
from bodyimage_lite.variance import knn_conditional_variance


def test_sample_efficiency_writes_table_and_plot_and_continues(tmp_path):
    kw = dict(
        out=tmp_path / "b", sizes=(12, 24), dims=(4, 6), iterations=10, n_test=10, data_dir=tmp_path / "d"
    )
    results = babbling.run_sample_efficiency(workers=1, progress=False, **kw)
    assert sorted(results["rows"]) == ["4d_n12", "4d_n24", "6d_n12", "6d_n24"]
    for row in results["rows"].values():
        # a 10-iteration network has no body mode: the row says so instead of inventing a number
        assert "failed" in row["network"] or 0 <= row["network"]["mask_match"]["mean"] <= 1
        assert "failed" in row["knn"] or 0 <= row["knn"]["mask_match"]["mean"] <= 1
    # the runs differ only in how many samples they saw, and the 6-D ones babbled the head
    config = (tmp_path / "b" / "6d_n12" / "config.json").read_text()
    assert '"n": 12' in config and '"subset_of": 24' in config and "HeadYaw" in config
    assert (tmp_path / "b" / "sample_efficiency.png").stat().st_size > 10_000
    assert "| 6 | 24 |" in (tmp_path / "b" / "babbling.md").read_text()
    stamp = (tmp_path / "b" / "4d_n12" / "model.pt").stat().st_mtime_ns
    babbling.run_sample_efficiency(workers=1, progress=False, **kw)  # nothing is redone
    assert (tmp_path / "b" / "4d_n12" / "model.pt").stat().st_mtime_ns == stamp
    c = babbling.curves(results)
    assert list(c[4]["n"]) == [12, 24] and c[6]["knn"].shape == (2,)
    with pytest.raises(SettingError, match="another output folder"):
        babbling.run_sample_efficiency(workers=1, progress=False, **{**kw, "iterations": 11})


def test_knn_at_other_postures_matches_the_samples_own_neighbourhoods(small_dataset):
    ranges = small_dataset.arm.joint_ranges
    own = knn_conditional_variance(small_dataset.motor, small_dataset.images, 5, query=[0, 3], ranges=ranges)
    at = knn_conditional_variance(
        small_dataset.motor, small_dataset.images, 5, at=small_dataset.motor[[0, 3]], ranges=ranges
    )
    np.testing.assert_allclose(at, own)
    with pytest.raises(ValueError, match="ranges"):
        knn_conditional_variance(small_dataset.motor, small_dataset.images, 5, at=small_dataset.motor[:2])


def test_sizes_below_k_are_refused(tmp_path):
    with pytest.raises(SettingError, match="at least k"):
        babbling.run_sample_efficiency(out=tmp_path, sizes=(5,), k=10)
