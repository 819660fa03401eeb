"""The masks, the pixel rules behind them and the masks' agreement, on cases worked out by hand."""

import numpy as np

from bodyimage_lite.masks import (
    AGREEMENT,
    body_mask,
    fully_covered,
    masked_on_white,
    object_pixels,
    pixel_agreement,
    segment_coverage,
    segment_true_mask,
    true_mask,
)


def test_body_mask_is_e_hat_at_most_t_component_by_component():
    e_hat = np.array([[[0.05, 0.10, 0.11]]])  # one pixel, R G B
    assert body_mask(e_hat, 0.10).tolist() == [[[True, True, False]]]  # T itself is body
    assert body_mask(e_hat, 0.0).tolist() == [[[False, False, False]]]
    variance = np.array([0.002, 0.004, 0.06])  # lesson 01's estimates, the same rule
    assert body_mask(variance, 0.004).tolist() == [True, True, False]


def test_true_mask_is_at_least_half_covered():
    coverage = np.array([[0.0, 0.4999, 0.5, 1.0]])
    assert true_mask(coverage).tolist() == [[False, False, True, True]]
    assert true_mask(coverage, min_coverage=1.0).tolist() == [[False, False, False, True]]


def _blocks(counts, side):
    """A (2 side, 2 side) bool segment whose four side x side blocks hold counts[i][j] body pixels
    (the first ones of each block, row by row)."""
    seg = np.zeros((2, 2, side * side), bool)
    for (i, j), n in np.ndenumerate(np.array(counts)):
        seg[i, j, :n] = True
    return seg.reshape(2, 2, side, side).transpose(0, 2, 1, 3).reshape(2 * side, 2 * side)


def test_segment_coverage_and_truth_of_4x4_blocks():
    # 8x8 -> 2x2: blocks of 16 pixels holding 0, 5, 8 and 16 body pixels
    seg = _blocks([[0, 5], [8, 16]], 4)
    cov = segment_coverage(seg, (2, 2))
    assert cov.dtype == np.float32
    assert cov.tolist() == [[0.0, 0.3125], [0.5, 1.0]]  # 5/16, 8/16, 16/16 exactly
    assert segment_true_mask(seg, (2, 2)).tolist() == [[False, False], [True, True]]  # 8 of 16 is half


def test_segment_coverage_and_truth_of_3x3_blocks():
    # 6x6 -> 2x2 (blocks of 9, not a power of two: Pillow's float box filter): 0, 4, 5 and 9 pixels
    seg = _blocks([[0, 4], [5, 9]], 3)
    cov = segment_coverage(seg, (2, 2))
    np.testing.assert_allclose(cov, [[0.0, 4 / 9], [5 / 9, 1.0]], rtol=1e-6)
    assert segment_true_mask(seg, (2, 2)).tolist() == [[False, False], [True, True]]  # 4/9 < 1/2 <= 5/9
    assert fully_covered(cov).tolist() == [[False, False], [False, True]]  # 9 of 9 is exactly 1.0


def test_object_pixels_are_at_least_half_covered():
    share = np.array([[0.0, 0.4375, 0.5, 1.0]])  # 0, 7, 8 and 16 of a 4x4 block
    assert object_pixels(share).tolist() == [[False, False, True, True]]


def test_fully_covered_is_all_of_the_pixel():
    cov = np.array([[0.0, 0.5, 15 / 16, 1.0]], np.float32)  # 15/16: the largest share below 1 at 60x80
    assert fully_covered(cov).tolist() == [[False, False, False, True]]
    outline = (cov > 0) & ~fully_covered(cov)
    assert outline.tolist() == [[False, True, True, False]]


def test_a_pixel_all_body_is_fully_covered_at_any_size():
    # why FULL_COVERAGE has no tolerance: a block all body averages to exactly 1.0, on the exact
    # count (240x320 -> 60x80, 120x160) and on Pillow's float path (other sizes, 45x60, 7x9)
    seg = np.ones((240, 320), bool)
    for size in [(60, 80), (120, 160), (45, 60), (50, 70), (7, 9)]:
        assert fully_covered(segment_coverage(seg, size)).all(), size


def test_pixel_agreement_codes_four_hand_made_pixels():
    true = np.array([[[False, True, True, False]]])  # (1, 1, 4)
    pred = np.array(
        [[[[False] * 3, [True] * 3, [True, False, True], [False, True, False]]]]
    )  # world right, body right, body with one channel missed, world with one channel extra
    code = pixel_agreement(true, pred)
    assert code.dtype == np.uint8 and code.tolist() == [[[0, 1, 2, 3]]]
    assert [AGREEMENT[c] for c in code.ravel()] == ["correct: world", "correct: body", "missed", "extra"]


def test_masked_on_white_keeps_the_body_and_whitens_the_rest():
    image = np.full((1, 2, 3), 0.25)
    mask = np.array([[[True, True, True], [True, False, True]]])
    assert masked_on_white(image, mask).tolist() == [[[0.25, 0.25, 0.25], [0.25, 1.0, 0.25]]]
