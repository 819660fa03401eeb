"""The gap decomposed: wrong components by class, and whether the data's e* gets them right."""

import numpy as np
import pytest

from bodyimage_lite.config import profile
from bodyimage_lite.dataset import load_dataset
from bodyimage_lite.experiments import decomposition
from bodyimage_lite.runs import NoThresholdError, write_json
from bodyimage_lite.training import train


def _case():
    # One sample of 1 x 5 pixels: coverage 1, 0.75, 0.25, 0, 0 (interior, outline body, outline world, world x2).
    coverage = np.array([[[1.0, 0.75, 0.25, 0.0, 0.0]]], np.float32)
    e_star = np.broadcast_to(
        np.array([0.0, 0.05, 0.15, 0.2, 0.02], np.float32)[None, None, :, None], (1, 1, 5, 3)
    )
    # The network misses the interior, gets the outline body right, calls the outline world and the
    # first world pixel body; the last world pixel (which the data make predictable) it also calls body.
    e_hat = np.broadcast_to(
        np.array([0.2, 0.05, 0.05, 0.05, 0.05], np.float32)[None, None, :, None], (1, 1, 5, 3)
    )
    return coverage, e_hat, e_star


def test_each_wrong_component_lands_in_its_class():
    coverage, e_hat, _ = _case()
    wrong = decomposition.classify(coverage, e_hat <= 0.1)
    counts = {k: int(v.sum()) for k, v in wrong.items()}
    assert counts == {"body interior": 3, "body outline": 0, "world outline": 3, "world": 6}


def test_learnable_and_data_limited_parts_add_up():
    coverage, e_hat, e_star = _case()
    d = decomposition.decompose(coverage, e_hat, e_star, 0.1)
    n = 15
    assert d["body interior"] == pytest.approx({"share": 3 / n, "ceiling_right": 3 / n, "ceiling_wrong": 0.0})
    # world: pixel 4 the ceiling gets right (e* 0.2 > T), pixel 5 it gets wrong too (e* 0.02 <= T)
    assert d["world"] == pytest.approx({"share": 6 / n, "ceiling_right": 3 / n, "ceiling_wrong": 3 / n})
    assert d["total_wrong"] == pytest.approx({"network": 12 / n, "ceiling": 3 / n})


def test_mask_match_by_arm_size():
    coverage, e_hat, e_star = _case()
    rows = decomposition.by_arm_size(coverage, e_hat, e_star, 0.1)
    big = next(r for r in rows if r["arm size"] == "over 10 %")  # 2 of 5 pixels are body: 40 %
    assert big["n"] == 1
    assert big["network"] == pytest.approx(3 / 15)  # 1 body pixel right of 5 predicted or true (x3)
    assert big["ceiling"] == pytest.approx(6 / 9)  # body 2 pixels right, pixel 5 extra
    assert all(r["n"] == 0 for r in rows if r is not big)


def test_the_appearance_is_split_into_interior_and_outline():
    coverage, _, _ = _case()
    clean = np.full((1, 1, 5, 3), 0.5, np.float32)
    # off by 0.01 on the interior, 0.03 on the outline body pixel, 0.3 in the world (which never counts)
    s_hat = clean + np.array([0.01, 0.03, 0.3, 0.3, 0.3], np.float32)[None, None, :, None]
    e_hat = np.full((1, 1, 5, 3), 0.05, np.float32)  # everything called body: the intersection is pixels 1-2
    a = decomposition.appearance_split(coverage, clean, s_hat, e_hat, 0.1)
    assert a["appearance_match"] == pytest.approx(1 - 0.02)
    assert a["interior"] == pytest.approx({"share": 0.5, "mean_error": 0.01, "error_share": 0.25})
    assert a["outline"] == pytest.approx({"share": 0.5, "mean_error": 0.03, "error_share": 0.75})
    # nothing called body: an empty intersection, appearance 1 by the paper's rule, no error to split
    none = decomposition.appearance_split(coverage, clean, s_hat, e_hat + 1.0, 0.1)
    assert none["appearance_match"] == 1.0 and none["interior"]["mean_error"] is None


def test_the_command_decomposes_a_trained_model(tmp_path, small_dataset_path):
    """`bodyimage decompose` end to end: a real (tiny) run, its T, K backgrounds a posture."""
    ds = load_dataset(small_dataset_path)
    train(ds, tmp_path / "run", profile("ci"), progress=False)
    with pytest.raises(NoThresholdError, match=r"threshold\.json is missing.*bodyimage evaluate --run"):
        decomposition.run_decomposition(tmp_path / "run", tmp_path / "d", n_postures=3, k=4, progress=False)
    write_json(tmp_path / "run" / "threshold.json", {"threshold": None, "error": "no body mode yet"})
    with pytest.raises(NoThresholdError, match=r"no body mode yet.*train it longer"):
        decomposition.run_decomposition(tmp_path / "run", tmp_path / "d", n_postures=3, k=4, progress=False)
    write_json(
        tmp_path / "run" / "threshold.json", {"threshold": 0.1, "method": "gmm"}
    )  # a tiny run has none
    r = decomposition.run_decomposition(tmp_path / "run", tmp_path / "d", n_postures=3, k=4, progress=False)
    assert r["settings"] == {"postures": 3, "k": 4, "seed": 2, "backgrounds": "mixed"}
    assert 0 <= r["classes"]["total_wrong"]["network"] <= 1
    assert sum(row["n"] for row in r["arm_sizes"]) == 3
    assert set(r["appearance"]) == {"network", "ceiling"}
    assert 0 <= r["appearance"]["ceiling"]["appearance_match"] <= 1
    assert {p.name for p in (tmp_path / "d").iterdir()} >= {"decomposition.json", "decomposition.md"}
