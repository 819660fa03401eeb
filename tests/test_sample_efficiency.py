"""The sample-efficiency experiment on a tiny budget (real data, real training), and its kNN estimate."""

import numpy as np
import pytest

from bodyimage_lite.config import SettingError
from bodyimage_lite.dataset import load_dataset
from bodyimage_lite.experiments import sample_efficiency
from bodyimage_lite.runs import write_json
from bodyimage_lite.variance import knn_conditional_variance


def test_sample_efficiency_writes_table_and_plot_and_continues(tmp_path):
    kw = dict(
        out=tmp_path / "b",
        sizes=(12, 24),
        dims=(4, 6),
        iterations=10,
        n_test=10,
        data_dir=tmp_path / "d",
        size="60x80",
    )
    results = sample_efficiency.run_sample_efficiency(workers=1, progress=False, **kw)
    assert sorted(results["rows"]) == ["4d_n12", "4d_n24", "6d_n12", "6d_n24"]
    assert set(results["empty_mask"]) == {"4", "6"} and all(
        0 <= v <= 1 for v in results["empty_mask"].values()
    )
    for row in results["rows"].values():
        # a 10-iteration network has no body mode: the row says so instead of inventing a number
        assert "failed" in row["network"] or 0 <= row["network"]["mask_match"]["mean"] <= 1
        assert "failed" in row["knn"] or 0 <= row["knn"]["mask_match"]["mean"] <= 1
        assert 1e-4 <= row["knn_truth_t"]["threshold"] <= 0.1
        assert 0 <= row["knn_truth_t"]["mask_match"]["mean"] <= 1
    # the runs differ only in how many samples they saw, and the 6-D ones babbled the head
    config = (tmp_path / "b" / "6d_n12" / "seed0" / "config.json").read_text()
    assert '"n": 12' in config and '"subset_of": 24' in config and "HeadYaw" in config
    assert (tmp_path / "b" / "sample_efficiency.png").stat().st_size > 10_000
    assert "| 6 | 24 |" in (tmp_path / "b" / "babbling.md").read_text()
    stamp = (tmp_path / "b" / "4d_n12" / "seed0" / "model.pt").stat().st_mtime_ns
    sample_efficiency.run_sample_efficiency(workers=1, progress=False, **kw)  # nothing is redone
    assert (tmp_path / "b" / "4d_n12" / "seed0" / "model.pt").stat().st_mtime_ns == stamp
    c = sample_efficiency.curves(results)
    assert list(c[4]["n"]) == [12, 24] and c[6]["knn"].shape == (2,)
    assert not np.isnan(c[6]["knn_truth_t"]).any()
    # a row made before an estimate existed is completed on the next call, without retraining
    del results["rows"]["4d_n24"]["knn_truth_t"]
    write_json(tmp_path / "b" / "babbling.json", results)
    again = sample_efficiency.run_sample_efficiency(workers=1, progress=False, **kw)
    assert "knn_truth_t" in again["rows"]["4d_n24"]
    assert (tmp_path / "b" / "4d_n12" / "seed0" / "model.pt").stat().st_mtime_ns == stamp
    with pytest.raises(SettingError, match="another output folder"):
        sample_efficiency.run_sample_efficiency(workers=1, progress=False, **{**kw, "iterations": 11})


def test_a_smaller_image_size_reaches_data_runs_and_table_and_is_kept(tmp_path):
    kw = dict(out=tmp_path / "b", sizes=(12,), dims=(4,), iterations=5, n_test=10, data_dir=tmp_path / "d")
    results = sample_efficiency.run_sample_efficiency(workers=1, progress=False, size="30x40", **kw)
    assert results["size"] == "30x40"
    assert load_dataset(tmp_path / "d" / "paper_train_n12_30x40.npz").images.shape[1:] == (30, 40, 3)
    config = (tmp_path / "b" / "4d_n12" / "seed0" / "config.json").read_text()
    assert '"height": 30' in config and '"width": 40' in config
    assert "images of 30x40" in (tmp_path / "b" / "babbling.md").read_text()
    # a folder of 30x40 runs is not mixed with runs of the paper's size
    with pytest.raises(SettingError, match="30x40 images, not 5, 10 and 60x80"):
        sample_efficiency.run_sample_efficiency(workers=1, progress=False, size="60x80", **kw)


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
        sample_efficiency.run_sample_efficiency(out=tmp_path, sizes=(5,), k=10)


def test_samples_to_reach_interpolates_on_a_log2_scale():
    n = [1000, 2000, 4000, 8000]
    assert sample_efficiency.samples_to_reach(n, [0.2, 0.4, 0.6, 0.8], 0.5) == pytest.approx(2000 * 2**0.5)
    assert sample_efficiency.samples_to_reach(n, [0.2, 0.4, 0.6, 0.8], 0.4) == pytest.approx(2000)
    assert sample_efficiency.samples_to_reach(n, [0.2, 0.4, 0.6, 0.8], 0.1) == 1000
    assert sample_efficiency.samples_to_reach(n, [0.2, 0.4, 0.6, 0.8], 0.9) is None
    # the first crossing, and a run with no body mode counts as 0
    assert sample_efficiency.samples_to_reach(n, [0.2, 0.6, 0.5, 0.8], 0.55) == pytest.approx(1000 * 2**0.875)
    assert sample_efficiency.samples_to_reach(n[:2], [np.nan, 0.8], 0.4) == pytest.approx(1000 * 2**0.5)
    assert sample_efficiency.samples_to_reach(n, [np.nan] * 4, 0.1) is None
