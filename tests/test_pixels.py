"""The 4-byte pixel arithmetic of data synthesis gives Pillow's bytes exactly (bodyimage_lite/pixels.py)."""

import numpy as np
from PIL import Image

from bodyimage_lite import pixels
from bodyimage_lite.backgrounds import RoomBackgrounds, rgbx_frame, upscale
from bodyimage_lite.pixels import area_coverage, area_downsample, area_downsample_rgba


def _frames(rng, n, shape):
    """Random frames, flat ones, two-level ones (the worst case for rounding) and saturated ones."""
    for i in range(n):
        kind = i % 4
        if kind == 0:
            yield rng.integers(0, 256, shape, dtype=np.uint8)
        elif kind == 1:
            yield np.full(shape, rng.integers(0, 256), np.uint8)
        elif kind == 2:
            lo, hi = sorted(rng.integers(0, 256, 2))
            yield np.where(rng.random(shape) < 0.5, lo, hi).astype(np.uint8)
        else:
            yield (255 * (rng.random(shape) < 0.5)).astype(np.uint8)


def test_the_byte_means_are_exact_in_every_lane():
    rng = np.random.default_rng(0)
    p = [rng.integers(0, 2**32, 200_000, dtype=np.uint64).astype(np.uint32) for _ in range(4)]
    mid = pixels._average(p[0], p[1], np.empty_like(p[0]))
    up = pixels._average(p[0], mid, np.empty_like(p[0]), up=True)
    mean4 = pixels._mean4(*p)

    def lane(v, k):
        return (v >> np.uint32(8 * k)) & np.uint32(255)

    for k in range(4):
        a, b, c, d = (lane(q, k) for q in p)
        np.testing.assert_array_equal(lane(mid, k), (a + b) >> 1)
        np.testing.assert_array_equal(lane(up, k), (3 * a + b + 2) >> 2)
        np.testing.assert_array_equal(lane(mean4, k), (a + b + c + d + 2) >> 2)


def test_upscale_is_pillows_bilinear_resize():
    rng = np.random.default_rng(1)
    drawings = list(_frames(rng, 40, (120, 160, 3))) + [RoomBackgrounds()(rng)[::2, ::2]]
    for i, small in enumerate(drawings):
        small = small[:, ::-1] if i % 3 == 0 else small  # the rooms' flip: a view with negative strides
        pillow = np.asarray(Image.fromarray(np.ascontiguousarray(small)).resize((320, 240), Image.BILINEAR))
        big = upscale(small)
        np.testing.assert_array_equal(big, pillow)
        assert rgbx_frame(big).shape == (240, 320, 4)  # the 4-byte pixels the composite takes whole
    assert rgbx_frame(np.ascontiguousarray(big)) is None and rgbx_frame(pillow) is None


def test_area_downsample_of_4_byte_pixels_is_pillows_box_filter():
    rng = np.random.default_rng(2)
    for rgba in _frames(rng, 40, (240, 320, 4)):
        for size in [(60, 80), (120, 160), (48, 64)]:  # the word path at 4x, Pillow's at the others
            plain = area_downsample(np.ascontiguousarray(rgba[..., :3]), size)
            fast = area_downsample_rgba(rgba, size)
            assert fast.flags.c_contiguous and fast.shape == (*size, 3)
            np.testing.assert_array_equal(fast, plain)


def test_area_coverage_counts_4x4_blocks_exactly():
    rng = np.random.default_rng(3)
    for p in (0.0, 0.01, 0.3, 0.99, 1.0):
        mask = rng.random((240, 320)) < p
        plain = np.clip(area_downsample(mask.astype(np.float32), (60, 80)), 0.0, 1.0)
        np.testing.assert_array_equal(area_coverage(mask), plain)
        # A mask that is not contiguous takes the 8-bit path.
        np.testing.assert_array_equal(area_coverage(mask[::-1]), plain[::-1])
