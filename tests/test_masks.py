"""The two masks and their agreement, on cases worked out by hand."""

import numpy as np

from bodyimage_lite.masks import AGREEMENT, body_mask, masked_on_white, pixel_agreement, true_mask


def test_body_mask_is_e_hat_at_most_t_component_by_component():
    e_hat = np.array([[[0.05, 0.10, 0.11]]])  # one pixel, R G B
    assert body_mask(e_hat, 0.10).tolist() == [[[True, True, False]]]  # T itself is body
    assert body_mask(e_hat, 0.0).tolist() == [[[False, False, False]]]


def test_true_mask_is_at_least_half_covered():
    coverage = np.array([[0.0, 0.4999, 0.5, 1.0]])
    assert true_mask(coverage).tolist() == [[False, False, True, True]]
    assert true_mask(coverage, min_coverage=1.0).tolist() == [[False, False, False, True]]


def test_pixel_agreement_codes_four_hand_made_pixels():
    true = np.array([[[False, True, True, False]]])  # (1, 1, 4)
    pred = np.array(
        [[[[False] * 3, [True] * 3, [True, False, True], [False, True, False]]]]
    )  # world right, body right, body with one channel missed, world with one channel extra
    code = pixel_agreement(true, pred)
    assert code.tolist() == [[[0, 1, 2, 3]]]
    assert [AGREEMENT[c] for c in code.ravel()] == ["correct: world", "correct: body", "missed", "extra"]


def test_masked_on_white_keeps_the_body_and_whitens_the_rest():
    image = np.full((1, 2, 3), 0.25)
    mask = np.array([[[True, True, True], [True, False, True]]])
    assert masked_on_white(image, mask).tolist() == [[[0.25, 0.25, 0.25], [0.25, 1.0, 0.25]]]
