"""The checks of lesson 02: data synthesis."""

from __future__ import annotations

import numpy as np

from bodyimage_lite import dataset
from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
)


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
        (
            "a 2 x 3 image (red arm (200, 10, 10) in the left column, green background (0, 255, 0))",
            red,
            left,
            green,
        ),
        (
            "a random 12 x 16 image",
            rng.integers(0, 256, (12, 16, 3), np.uint8),
            rng.random((12, 16)) < 0.4,
            rng.integers(0, 256, (12, 16, 3), np.uint8),
        ),
    ]
    for case, render, mask, background in cases:
        got = ex.call(
            student,
            (render, mask, background),
            case,
            error_hints=[
                (
                    "broadcast",
                    Hint(
                        "the (H, W) mask has no colour axis, so it cannot broadcast against the (H, W, 3) "
                        "images.",
                        "give the mask a last axis of length 1 (index it with None there).",
                    ),
                )
            ],
        )
        expected = dataset.composite(render, mask, background)

        def channels(arr, expected=expected):
            ok = [np.array_equal(arr[..., c], expected[..., c]) for c in range(3)]
            return (
                Hint(
                    "only some colour channels are right: the mask must choose all three channels of a "
                    "pixel alike.",
                    "give the mask a last axis of length 1, so that it broadcasts over R, G and B.",
                )
                if (any(ok) and not all(ok))
                else None
            )

        mistakes = [
            (
                dataset.composite(render, ~mask, background),
                "the mask is inverted: take the render where mask is True.",
            ),
            (render * mask[..., None], "the background must fill the pixels outside the mask."),
        ]
        ex.compare(
            got,
            expected,
            case,
            "the image",
            mistakes=mistakes,
            dtype="uint8",
            diagnose=channels,
            dtype_hint="keep the images' uint8: choosing each pixel from one image or the other keeps the "
            "dtype, while multiplying by a float mask makes floats.",
        )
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


_RESHAPE_HINT = Hint(
    "your blocks mix rows and columns: each block must hold f neighbouring rows and f neighbouring columns.",
    "reshape to (H // f, f, W // f, f, C), so that a block's rows and its columns get axes of their own, "
    "then average those two axes.",
)


def area_downsample(student) -> None:
    """Check exercise 2.2: ``area_downsample(image, factor)``.

    image (H, W, C) float or uint8 -> (H / factor, W / factor, C) float64, the mean of each
    factor x factor block.
    """
    ex = _Exercise("2.2")
    rng = np.random.default_rng(22)
    cases = [
        (
            "the 2 x 4 one-channel image [[0, 1, 2, 3], [4, 5, 6, 7]] with factor 2",
            np.arange(8.0).reshape(2, 4, 1),
            2,
        ),
        ("a random 4 x 6 uint8 RGB image with factor 2", rng.integers(0, 256, (4, 6, 3), np.uint8), 2),
        ("a random 12 x 18 float RGB image with factor 3", rng.random((12, 18, 3)), 3),
    ]
    for case, image, f in cases:
        got = ex.call(student, (image, f), case)
        expected = _block_mean(image, f)
        nearest = (
            "that samples one pixel per block (nearest neighbour); average all f x f pixels of each block."
        )
        mistakes = [
            (image[::f, ::f], nearest),
            (image[f // 2 :: f, f // 2 :: f], nearest),
            (_block_mean(image, f, "rows-cols"), _RESHAPE_HINT),
            (_block_mean(image, f, "strided"), _RESHAPE_HINT),
            (
                np.floor(expected),
                "the mean of a block is rarely a whole number: do not round it or cast it to uint8.",
            ),
        ]
        shape_hints = {expected.shape[:2]: "keep the colour axis: the result is (H / f, W / f, C)."}
        ex.compare(
            got,
            expected,
            case,
            "the downsampled image",
            mistakes=mistakes,
            dtype="float",
            shape_hints=shape_hints,
            dtype_hint="return floats: the mean of a block is rarely a whole number (do not cast to uint8).",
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
    cases = [
        ("the 2 x 10 mask with factor 2 (blocks covered 4, 2, 1, 3 and 0 of 4)", hand, 2),
        ("a random 12 x 16 mask with factor 4", rand, 4),
    ]
    no_colour = Hint(
        "the mask is (H, W), with no colour axis: a block mean written for (H, W, C) images does not fit it.",
        "reshape the mask to (H // f, f, W // f, f), without the colour axis, or give it one of length 1.",
    )
    for case, mask, f in cases:
        got = ex.call(student, (mask, f), case, error_hints=[("reshape", no_colour), ("unpack", no_colour)])
        coverage = _block_mean(mask, f)
        rule = "the rule is a coverage of at least half of the block, not any or all of its pixels."
        mistakes = [
            (coverage > 0.5, "use >= 0.5: a block exactly half covered counts as body."),
            (coverage > 0, rule),
            (coverage == 1, rule),
            (_block_mean(mask, f, "rows-cols") >= 0.5, _RESHAPE_HINT),
            (_block_mean(mask, f, "strided") >= 0.5, _RESHAPE_HINT),
        ]
        ex.compare(
            got,
            coverage >= 0.5,
            case,
            "the mask",
            mistakes=mistakes,
            dtype="bool",
            dtype_hint="compare the coverage with 0.5: that gives bools.",
        )
    _correct("ground_truth_mask marks a block as body where at least half of it is covered.")
