"""The checks of lesson 02: data synthesis."""

from __future__ import annotations

import numpy as np

from bodyimage_lite import dataset
from bodyimage_lite.checks.feedback import Case, Hint, Result, _correct, _Exercise


def _one_channel(render, mask, background):
    """The mask applied to the red channel only (a typical mistake of 2.1)."""
    out = background.copy()
    out[..., 0][mask] = render[..., 0][mask]
    return out


def composite(student) -> None:
    """Check exercise 2.1: ``composite(render, mask, background)``.

    render (H, W, 3) uint8, mask (H, W) bool, background (H, W, 3) uint8 -> (H, W, 3) uint8: the render
    where mask is True, the background elsewhere. Reference: ``dataset.composite``.
    """
    ex = _Exercise("2.1")
    red, green = np.zeros((2, 3, 3), np.uint8), np.zeros((2, 3, 3), np.uint8)
    red[...] = (200, 10, 10)
    green[...] = (0, 255, 0)
    left = np.zeros((2, 3), bool)
    left[:, 0] = True
    rng = np.random.default_rng(21)
    cases = [
        Case(
            "a 2 x 3 image (red arm (200, 10, 10) in the left column, green background (0, 255, 0))",
            (red, left, green),
        ),
        Case(
            "a random 12 x 16 image",
            (
                rng.integers(0, 256, (12, 16, 3), np.uint8),
                rng.random((12, 16)) < 0.4,
                rng.integers(0, 256, (12, 16, 3), np.uint8),
            ),
        ),
    ]
    mistakes = [
        (
            lambda r, m, b: np.where(m, r, b),
            Hint(
                "the mask has no colour axis, so it cannot broadcast against the colour images.",
                "the mask's shape: give it a last axis of length 1.",
            ),
        ),
        (
            lambda r, m, b: dataset.composite(r, ~m, b),
            Hint("the mask is inverted: take the render where the mask is True.", "swap the two images."),
        ),
        (
            lambda r, m, b: r * m[..., None],
            Hint(
                "the background must fill the pixels outside the mask.",
                "where the mask is False, the pixel comes from the background, not zero.",
            ),
        ),
        (
            lambda r, m, b: r * m[..., None] + b * (1.0 - m[..., None]),
            Hint(
                "keep the images' uint8: choosing each pixel from one image or the other keeps the dtype, "
                "while multiplying by a float mask makes floats.",
                "choose pixels instead of blending them, or cast the blend back to uint8.",
            ),
        ),
        (
            _one_channel,
            Hint(
                "only the red channel follows the mask: the mask must choose all three channels of a "
                "pixel alike.",
                "the channel you index: take every channel of the masked pixels.",
            ),
        ),
    ]
    ex.check(student, cases, dataset.composite, Result("the image", "uint8"), mistakes)
    _correct("composite keeps the arm's pixels and takes the background everywhere else.")


def _block_mean(x: np.ndarray, f: int, layout: str = "right") -> np.ndarray:
    """Mean of each f x f block of x (H, W[, C]).

    ``layout``: "right", or one of the usual wrong reshapes, "rows-cols" and "strided".
    """
    h, w, rest = x.shape[0] // f, x.shape[1] // f, x.shape[2:]
    x = np.asarray(x, np.float64)
    if layout == "rows-cols":
        return x.reshape(h, w, f, f, *rest).mean(axis=(2, 3))
    if layout == "strided":
        return x.reshape(f, h, f, w, *rest).mean(axis=(0, 2))
    return x.reshape(h, f, w, f, *rest).mean(axis=(1, 3))


def _block_mean_hwc(image: np.ndarray, f: int) -> np.ndarray:
    """2.2's block mean written for (H, W, C) images only: unpacking a 2-D mask's shape raises."""
    h, w, c = image.shape
    return image.reshape(h // f, f, w // f, f, c).mean(axis=(1, 3))


_RESHAPE_HINT = Hint(
    "your blocks mix rows and columns: each block must hold f neighbouring rows and f neighbouring columns.",
    "the shape you reshape to: a block's rows and its columns each need an axis of their own, next to "
    "the axis that counts the blocks.",
)


def area_downsample(student) -> None:
    """Check exercise 2.2: ``area_downsample(image, factor)``.

    image (H, W, C) float or uint8 -> (H / factor, W / factor, C) float64, the mean of each
    factor x factor block.
    """
    ex = _Exercise("2.2")
    rng = np.random.default_rng(22)
    cases = [
        Case(
            "the 2 x 4 one-channel image [[0, 1, 2, 3], [4, 5, 6, 7]] with factor 2",
            (np.arange(8.0).reshape(2, 4, 1), 2),
        ),
        Case("a random 4 x 6 uint8 RGB image with factor 2", (rng.integers(0, 256, (4, 6, 3), np.uint8), 2)),
        Case("a random 12 x 18 float RGB image with factor 3", (rng.random((12, 18, 3)), 3)),
        Case("a random 6 x 6 float RGB image with factor 3", (rng.random((6, 6, 3)), 3)),
    ]
    nearest = Hint(
        "that samples one pixel per block, nearest neighbour; average all the pixels of each block.",
        "the step slicing: replace it by a mean over each block.",
    )
    rounded = Hint(
        "the mean of a block is rarely a whole number: do not round it or cast it to uint8.",
        "the last step: drop the rounding or the cast.",
    )
    mistakes = [
        (lambda im, f: im[::f, ::f], nearest),
        (lambda im, f: im[f // 2 :: f, f // 2 :: f], nearest),
        (lambda im, f: _block_mean(im, f, "rows-cols"), _RESHAPE_HINT),
        (lambda im, f: _block_mean(im, f, "strided"), _RESHAPE_HINT),
        (lambda im, f: np.floor(_block_mean(im, f)), rounded),
        (lambda im, f: _block_mean(im, f).astype(im.dtype), rounded),
        (
            lambda im, f: _block_mean(im, f)[..., 0],
            Hint("keep the colour axis: the result has C channels, as the image has.", "the colour axis."),
        ),
    ]
    ex.check(
        student,
        cases,
        lambda im, f: _block_mean(im, f),
        Result("the downsampled image", "float", rtol=1e-9, atol=1e-9, cond=30),
        mistakes,
    )
    _correct("area_downsample averages each factor x factor block.")


def ground_truth_mask(student) -> None:
    """Check exercise 2.3: ``ground_truth_mask(mask, factor)``.

    mask (H, W) bool -> (H / factor, W / factor) bool: True where at least half of the block is body.
    """
    ex = _Exercise("2.3")
    hand = np.zeros((2, 10), bool)
    hand[:, 0:2] = True  # block 0: 4 of 4
    hand[0, 2:4] = True  # block 1: 2 of 4, exactly half
    hand[0, 4] = True  # block 2: 1 of 4
    hand[:, 6] = True
    hand[0, 7] = True  # block 3: 3 of 4; block 4 empty
    rng = np.random.default_rng(23)
    rand = rng.random((12, 16)) < 0.5
    rand[:4, :4] = False
    rand[:2, :4] = True  # one block exactly half covered
    square = rng.random((9, 9)) < 0.5
    cases = [
        Case("the 2 x 10 mask with factor 2 (blocks covered 4, 2, 1, 3 and 0 of 4)", (hand, 2)),
        Case("a random 12 x 16 mask with factor 4", (rand, 4)),
        Case("a random 9 x 9 mask with factor 3", (square, 3)),
    ]
    rule = Hint(
        "the rule is a coverage of at least half of the block, not any or all of its pixels.",
        "compare the block's mean with one half.",
    )
    mistakes = [
        (
            lambda m, f: _block_mean(m, f) > 0.5,
            Hint(
                "a block exactly half covered counts as body: at least half, not more than half.",
                "the comparison with one half: it must include equality.",
            ),
        ),
        (lambda m, f: _block_mean(m, f) > 0, rule),
        (lambda m, f: _block_mean(m, f) == 1, rule),
        (lambda m, f: _block_mean(m, f, "rows-cols") >= 0.5, _RESHAPE_HINT),
        (lambda m, f: _block_mean(m, f, "strided") >= 0.5, _RESHAPE_HINT),
        (
            _block_mean_hwc,
            Hint(
                "the mask has no colour axis: a block mean written for colour images does not fit it.",
                "the shape you reshape to, or unpack: two axes here, not three.",
            ),
        ),
        (
            lambda m, f: _block_mean(m, f),
            Hint("return the mask, bools, not the coverage.", "compare the coverage with one half."),
        ),
    ]
    ex.check(student, cases, lambda m, f: _block_mean(m, f) >= 0.5, Result("the mask", "bool"), mistakes)
    _correct("ground_truth_mask marks a block as body where at least half of it is covered.")
