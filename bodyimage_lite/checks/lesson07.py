"""The checks of lesson 07: what counts as body."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from bodyimage_lite.checks.feedback import Case, Hint, Result, _correct, _Exercise


def _share(pred: np.ndarray, coverage: np.ndarray, at_least: float = 0.5, strict: bool = False) -> float:
    """The share of the object's components (pixels covered at least ``at_least``, more than it when
    ``strict``, x 3 channels) that ``pred`` calls body, over all samples together."""
    pixels = coverage > at_least if strict else coverage >= at_least
    obj = np.broadcast_to(pixels[..., None], pred.shape)
    return float((obj & pred).sum() / max(obj.sum(), 1))


def object_share(student) -> None:
    """Check exercise 7.1: ``object_share(pred_mask, object_coverage)`` -> float in [0, 1]."""
    ex = _Exercise("7.1")
    cov = np.zeros((2, 4, 4), np.float32)
    cov[0, 0, :2] = 1.0
    cov[1, 3, 3] = 0.4  # under half covered: not an object pixel
    cov[1, 0, 0] = 0.5  # exactly half covered: an object pixel
    pred = np.zeros((2, 4, 4, 3), bool)
    pred[0, 0, 0] = True
    pred[0, 0, 1, 0] = True
    pred[1, 3, 3] = True
    pred[1, 0, 0, 0] = True
    rng = np.random.default_rng(71)
    big_cov = rng.uniform(0, 1, (6, 10, 12)).astype(np.float32) * (rng.uniform(size=(6, 10, 12)) < 0.3)
    big_pred = rng.uniform(size=(6, 10, 12, 3)) < 0.4
    cases = [
        Case(
            "three object pixels (one exactly half covered), one taken in all channels and two in one "
            "channel, and a pixel 0.4 covered taken in all channels",
            (pred, cov),
        ),
        Case("a random case", (big_pred, big_cov)),
    ]
    mistakes = [
        (
            lambda p, c: float(((c >= 0.5) & p.any(-1)).sum() / max((c >= 0.5).sum(), 1)),
            Hint(
                "count R, G and B as separate components, not pixels.",
                "the object's pixels need the mask's channel axis: one of length 1, broadcast to 3.",
            ),
        ),
        (
            lambda p, c: _share(p, c, at_least=0.0, strict=True),
            Hint(
                "an object pixel is one at least half covered, not one with any coverage.",
                "the comparison of the coverage: with one half.",
            ),
        ),
        (
            lambda p, c: _share(p, c, strict=True),
            Hint(
                "a pixel exactly half covered is an object pixel: at least half, not more than half.",
                "the comparison with one half: it must include equality.",
            ),
        ),
        (
            lambda p, c: float((np.broadcast_to((c >= 0.5)[..., None], p.shape) & p).sum() / max(p.sum(), 1)),
            Hint(
                "divide by the object's components, not the mask's.",
                "the denominator: the count of the object's components.",
            ),
        ),
        (
            lambda p, c: float(
                np.mean([_share(q[None], o[None]) for q, o in zip(p, c, strict=True) if (o >= 0.5).any()])
            ),
            Hint(
                "pool the components of all samples, then divide once: a mean of per-sample shares "
                "weighs a sample with a small object as much as one with a large object.",
                "the order of the steps: count over all samples first, divide last.",
            ),
        ),
    ]
    ex.check(student, cases, _share, Result("the share", rtol=1e-9, cond=30), mistakes)
    _correct("object_share counts the object's components inside the body mask.")


def _touching(arm, obj, structure=None, wrap: bool = False, overlap: bool = False) -> np.ndarray:
    """(N,) bool: some object pixel is an arm pixel or beside one, with the arm grown by ``structure``
    (the 4-neighbour cross within each image by default), by np.roll (``wrap``) or not at all."""
    m = arm > 0
    if overlap:
        grown = m
    elif wrap:
        grown = m | np.roll(m, 1, 1) | np.roll(m, -1, 1) | np.roll(m, 1, 2) | np.roll(m, -1, 2)
    else:
        four = ndimage.generate_binary_structure(2, 1)[None]
        grown = ndimage.binary_dilation(m, four if structure is None else structure)
    return ((obj > 0) & grown).any((1, 2))


def touching_samples(student) -> None:
    """Check exercise 7.2: ``touching_samples(arm_coverage, object_coverage)`` -> (N,) bool."""
    ex = _Exercise("7.2")
    arm = np.zeros((3, 5, 5), np.float32)
    arm[:, 2, 2] = 0.3
    obj = np.zeros((3, 5, 5), np.float32)
    obj[0, 2, 3] = 1.0  # beside the arm
    obj[1, 3, 3] = 1.0  # diagonal: not a 4-neighbour
    obj[2, 0, 0] = 1.0  # far away
    rng = np.random.default_rng(72)
    big_arm = (rng.uniform(size=(8, 9, 9)) < 0.1).astype(np.float32)
    big_obj = (rng.uniform(size=(8, 9, 9)) < 0.05).astype(np.float32)
    # An arm in one sample, an object at the same place in the next; an arm in the top row, an object
    # in the bottom row: neither touches (the samples are separate images; the image does not wrap).
    apart = np.zeros((4, 5, 5), np.float32)
    apart[0, 2, 2] = apart[2, 0, 2] = 1.0
    apart_obj = np.zeros((4, 5, 5), np.float32)
    apart_obj[1, 2, 2] = apart_obj[2, 4, 2] = apart_obj[3, 2, 2] = 1.0
    # faint coverages: an arm pixel 0.3 covered and an object pixel 0.2 covered still count
    faint, faint_obj = np.zeros((2, 4, 4), np.float32), np.zeros((2, 4, 4), np.float32)
    faint[:, 1, 1] = 0.3
    faint_obj[0, 1, 2] = 0.2
    faint_obj[1, 3, 3] = 0.2
    cases = [
        Case("an object beside, diagonal to and far from one arm pixel", (arm, obj)),
        Case(
            "an arm and an object in neighbouring samples, and across the image's top and bottom edges",
            (apart, apart_obj),
        ),
        Case("an arm pixel 0.3 covered, beside and far from an object pixel 0.2 covered", (faint, faint_obj)),
        Case("random arms and objects", (big_arm, big_obj)),
    ]
    mistakes = [
        (
            lambda a, o: _touching(a, o, structure=np.ones((1, 3, 3), bool)),
            Hint(
                "diagonal pixels are not 4-neighbours: grow the arm up, down, left and right only.",
                "the structure you grow the arm with: a cross, not a full square.",
            ),
        ),
        (
            lambda a, o: _touching(a, o, overlap=True),
            Hint(
                "an object beside the arm touches it too: grow the arm by one pixel first.",
                "the arm's pixels, before you compare them with the object's: grown.",
            ),
        ),
        (
            lambda a, o: _touching(a, o, structure=ndimage.generate_binary_structure(3, 1)),
            Hint(
                "grow the arm within each image only: on a stack of images scipy's default structure "
                "also grows it into the samples before and after.",
                "the structure's shape: one sample deep, a cross in the image's two axes.",
            ),
        ),
        (
            lambda a, o: _touching(a, o, wrap=True),
            Hint(
                "rolling an image wraps around its edges: a pixel in the top row is not beside one in the "
                "bottom row.",
                "the shift: pad the image instead of rolling it, or dilate with scipy.",
            ),
        ),
        (
            lambda a, o: _touching(np.where(a >= 0.5, a, 0), np.where(o >= 0.5, o, 0)),
            Hint(
                "here any coverage counts: an arm or object pixel is one with coverage above 0, not at "
                "least half as for 7.1's object pixels.",
                "the comparison of each coverage: with 0.",
            ),
        ),
    ]
    ex.check(student, cases, _touching, Result("the touching samples", "bool"), mistakes)
    _correct("touching_samples finds the samples where the object touches the arm.")
