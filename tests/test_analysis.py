"""Where masks fail and a window on the arm's outline (analysis), and the table of a model's scores beside the paper (report)."""

import numpy as np
import pytest

from bodyimage_lite.analysis import mask_match_by_arm_size, missed_body, outline_window, where_masks_fail
from bodyimage_lite.metrics import Scores, appearance_match, mask_match
from bodyimage_lite.report import results_table


def _evaluation(pred, true):
    s = np.zeros(pred.shape, np.float32)
    return Scores(s, s, pred, true, s, mask_match(pred, true), appearance_match(s, s, pred, true), 0.1)


def test_where_masks_fail_puts_a_one_pixel_shift_on_the_edge():
    true = np.zeros((1, 20, 20), bool)
    true[0, 5:15, 5:15] = True
    pred = np.broadcast_to(np.roll(true, 1, axis=2)[..., None], (1, 20, 20, 3)).copy()
    f = where_masks_fail(_evaluation(pred, true), width=1)
    assert f["edge"] == pytest.approx(1.0) and f["world"] == 0 and f["body_interior"] == 0
    assert f["missed"] == f["extra"] == 30  # one column of 10 pixels x 3 channels each way


def test_where_masks_fail_sees_far_extras_in_the_world():
    true = np.zeros((1, 20, 20), bool)
    true[0, 2:6, 2:6] = True
    pred = np.zeros((1, 20, 20, 3), bool)
    pred[0, 2:6, 2:6] = True
    pred[0, 15, 15] = True
    f = where_masks_fail(_evaluation(pred, true))
    assert f["world"] == pytest.approx(1.0) and f["extra"] == 3


def test_missed_body_counts_a_dropped_channel_inside_the_arm():
    true = np.zeros((1, 20, 20), bool)
    true[0, 5:15, 5:15] = True  # 100 pixels: 36 on the one-pixel outline band inside, 64 within
    pred = np.broadcast_to(true[..., None], (1, 20, 20, 3)).copy()
    pred[0, 7:13, 7:13, 0] = False  # R dropped on 36 interior pixels
    m = missed_body(_evaluation(pred, true))
    assert m["R"] == pytest.approx(0.36) and m["G"] == m["B"] == 0
    assert m["all"] == pytest.approx(36 / 300) and m["edge"] == 0 and m["interior"] > 0


def test_comparison_table_puts_the_paper_beside_the_model():
    true = np.zeros((2, 4, 4), bool)
    true[0, :2] = True
    pred = np.broadcast_to(true[..., None], (2, 4, 4, 3)).copy()
    table = results_table(_evaluation(pred, true).summary())
    assert "88.8 ± 13.3 %" in table and "100.0 ± 0.0 %" in table and "(1 of 2)" in table


def test_mask_match_by_arm_size_puts_each_sample_in_one_bin():
    true = np.zeros((3, 10, 10), bool)
    true[1, :1, :1] = True  # 1 %
    true[2, :5] = True  # 50 %
    pred = np.broadcast_to(true[..., None], (3, 10, 10, 3)).copy()
    rows = mask_match_by_arm_size(_evaluation(pred, true))
    assert [r["n"] for r in rows] == [1, 1, 0, 0, 0, 1]
    assert rows[0]["mask_match"] == 1.0 and np.isnan(rows[2]["mask_match"])


def test_a_model_scored_without_a_body_mode_says_so_in_its_table():
    true = np.zeros((2, 4, 4), bool)
    pred = np.broadcast_to(true[..., None], (2, 4, 4, 3)).copy()
    metrics = _evaluation(pred, true).summary()
    metrics.update(threshold_method="gmm", threshold_reason="no body mode yet, gmm's crossing used")
    assert "no body mode" in results_table(metrics)
    metrics["threshold_reason"] = "the paper's raw GMM found a body mode"
    assert "no body mode" not in results_table(metrics)


def test_outline_window_is_centred_on_a_partly_covered_pixel():
    cov = np.zeros((60, 80), np.float32)
    cov[20:40, 30:50] = 1.0
    cov[20:40, 50] = 0.5  # the right edge is partly covered
    r0, r1, c0, c1 = outline_window(cov, size=(15, 20))
    assert (r1 - r0, c1 - c0) == (15, 20)
    assert 0 < cov[(r0 + r1) // 2, (c0 + c1) // 2] < 1


def test_outline_window_of_a_bool_mask_stays_inside_the_image():
    mask = np.zeros((60, 80), bool)
    mask[50:, 70:] = True  # the corner: the window must be shifted in
    r0, r1, c0, c1 = outline_window(mask, size=(15, 20))
    assert (r0, r1, c0, c1) == (45, 60, 60, 80)
    assert mask[r0:r1, c0:c1].any() and (~mask[r0:r1, c0:c1]).any()
    assert outline_window(np.zeros((60, 80)), size=(10, 10)) == (25, 35, 35, 45)
