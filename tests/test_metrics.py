from types import SimpleNamespace

import numpy as np
import pytest

from bodyimage_lite.masks import body_mask
from bodyimage_lite.metrics import (
    appearance_match,
    authors_ground_truth,
    mask_match,
    mask_match_vs_threshold,
    score_predictions,
    summarise,
)


def test_mask_match_on_hand_made_masks():
    true = np.zeros((3, 4, 4), bool)
    pred = np.zeros((3, 4, 4, 3), bool)
    true[0, :2] = True  # 8 pixels -> 24 components
    pred[0, :1] = True  # 4 pixels x 3 channels = 12 inside
    true[1, 0, 0] = True
    pred[1, 0, 0, 0] = True  # one channel of one pixel: 1 / 3
    pred[1, 3, 3, :] = True  # 3 extra components: 1 / 6
    # sample 2: nothing true, nothing predicted -> 1
    np.testing.assert_allclose(mask_match(pred, true), [0.5, 1 / 6, 1.0])


def test_appearance_match_over_the_intersection_only():
    true = np.ones((2, 2, 2), bool)
    pred = np.zeros((2, 2, 2, 3), bool)
    pred[0, 0, 0, :] = True
    s = np.zeros((2, 2, 2, 3))
    s_hat = np.zeros((2, 2, 2, 3))
    s_hat[0, 0, 0] = [0.1, 0.2, 0.3]  # mean error 0.2 over the intersection
    s_hat[0, 1, 1] = 1.0  # outside the predicted mask: ignored
    np.testing.assert_allclose(appearance_match(s_hat, s, pred, true), [0.8, 1.0])


def test_shapes_must_agree_and_summary():
    with pytest.raises(ValueError, match="mask shapes differ"):
        mask_match(np.zeros((2, 4, 4, 3), bool), np.zeros((2, 5, 4), bool))
    assert summarise([0.5, 1.0]) == {"mean": 0.75, "std": 0.25, "n": 2}


def test_authors_protocol_on_a_hand_checkable_case():
    """Two pixels of four: one all arm, one that the arm grazes (25 %): under the authors' rule (not
    exact green) both are body; under the kit's (at least half covered) only the first."""

    green = (0, 153, 0)
    clean = np.array([[[255, 255, 255], [60, 150, 60]], [green, green]], np.uint8)[None]  # (1, 2, 2, 3)
    coverage = np.array([[[1.0, 0.25], [0.0, 0.0]]], np.float32)
    ds = SimpleNamespace(clean=clean, coverage=coverage, true_mask=lambda: coverage >= 0.5)
    np.testing.assert_array_equal(authors_ground_truth(ds), [[[True, True], [False, False]]])
    e_hat = np.full((1, 2, 2, 3), 0.5, np.float32)
    e_hat[0, 0, 0] = 0.01  # only the arm pixel is predicted body, in all three channels
    s_hat = np.zeros((1, 2, 2, 3), np.float32)
    s_hat[0, 0, 0] = 1.2  # unclipped, as the authors evaluate it
    kit = score_predictions(np.clip(s_hat, 0, 1), e_hat, 0.056, ds, "kit")
    authors = score_predictions(s_hat, e_hat, 0.056, ds, "authors")
    assert kit.mask_match[0] == 1.0 and authors.mask_match[0] == 0.5  # 3 of 3 components; 3 of 6
    assert kit.appearance_match[0] == 1.0
    assert authors.appearance_match[0] == pytest.approx(0.8)  # 1 - |1.2 - 1.0| over the 3 components
    with pytest.raises(ValueError, match="protocol must be one of"):
        score_predictions(s_hat, e_hat, 0.056, ds, "paper")


def test_mask_match_vs_threshold_by_hand():
    # one 1 x 2 image: the left pixel is body; e_hat 0.02 on the left, 0.2 on the right (all channels)
    e_hat = np.zeros((1, 1, 2, 3))
    e_hat[0, 0, 0], e_hat[0, 0, 1] = 0.02, 0.2
    true = np.array([[[True, False]]])
    curve = mask_match_vs_threshold(e_hat, true, [0.0, 0.05, 0.5])
    # T = 0: nothing predicted, IoU 0; T = 0.05: exactly the body, 1; T = 0.5: all 6 components, 3 / 6
    assert np.allclose(curve["threshold"], [0.0, 0.05, 0.5])
    assert np.allclose(curve["mean"], [0.0, 1.0, 0.5])
    assert np.allclose(curve["std"], 0.0)


def test_mask_match_vs_threshold_matches_the_metric():
    rng = np.random.default_rng(0)
    e_hat, true = rng.random((4, 5, 6, 3)) * 0.3, rng.random((4, 5, 6)) < 0.3
    ts = np.linspace(0, 0.3, 7)
    curve = mask_match_vs_threshold(e_hat, true, ts)
    for t, mean, std in zip(ts, curve["mean"], curve["std"]):
        ious = mask_match(body_mask(e_hat, t), true)
        assert mean == pytest.approx(ious.mean()) and std == pytest.approx(ious.std())
