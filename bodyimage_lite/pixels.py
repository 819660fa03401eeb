"""Resizing images and masks: the area average, the nearest pixel, a mask's coverage of each output pixel.

The data synthesis uses Pillow's two resizes, byte for byte, on 4-byte pixels packed in uint32 words.

Pillow resizes in two passes (horizontal, then vertical), rounding to a byte after each, with taps in
fixed point. For the two factors the kit uses those taps are exact binary fractions, so each pass is a
rounded mean of bytes:

- bilinear 2x upscale (``backgrounds.upscale``, 120x160 -> 240x320): 3/4 of the nearest pixel and 1/4 of
  the next, (3a + b + 2) >> 2, which is ceil((a + floor((a + b) / 2)) / 2); at the border the one pixel;
- box 4x downsample (``dataset``'s area-average, 240x320 -> 60x80): (p0 + p1 + p2 + p3 + 2) >> 2.

Both are written with averages of two bytes taken on a whole word at once, a byte per lane, without
carries between lanes (SWAR), so one numpy pass does all four channels. ``tests/test_pixels.py`` checks
them against Pillow.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

_LOW_BITS = np.uint32(0x01010101)  # the lowest bit of every byte
_HIGH_BITS = np.uint32(0xFEFEFEFE)  # the other seven


def words(four: np.ndarray) -> np.ndarray:
    """(H, W, 4) uint8 C-contiguous pixels -> the same memory as (H, W) uint32 words."""
    return four.view(np.uint32)[..., 0]


def _average(a: np.ndarray, b: np.ndarray, out: np.ndarray, up: bool = False) -> np.ndarray:
    """``out`` = (a + b) / 2 rounded down (``up``: rounded up) in every byte of uint32 words ``a``, ``b``."""
    half = a ^ b
    half &= _HIGH_BITS
    half >>= 1
    if up:
        np.bitwise_or(a, b, out=out)
        out -= half
    else:
        np.bitwise_and(a, b, out=out)
        out += half
    return out


def double(w: np.ndarray, axis: int, out: np.ndarray | None = None) -> np.ndarray:
    """Pillow's bilinear 2x upscale along ``axis`` (0 or 1) of (h, w) uint32 words: (2h, w) or (h, 2w)."""
    h, wd = w.shape
    if out is None:
        out = np.empty((2 * h, wd) if axis == 0 else (h, 2 * wd), np.uint32)
    # The slices are written out for each axis: numpy runs them in memory order that way.
    if axis == 0:
        before, after = w[:-1], w[1:]
        out[:1], out[-1:] = w[:1], w[-1:]
        even, odd = out[2::2], out[1:-1:2]
    else:
        before, after = w[:, :-1], w[:, 1:]
        out[:, :1], out[:, -1:] = w[:, :1], w[:, -1:]
        even, odd = out[:, 2::2], out[:, 1:-1:2]
    mid = _average(before, after, np.empty_like(before))  # each pair of neighbours, once
    _average(after, mid, even, up=True)  # output 2k: 3/4 of pixel k, 1/4 of pixel k - 1
    _average(before, mid, odd, up=True)  # output 2k + 1: 3/4 of pixel k, 1/4 of pixel k + 1
    return out


def _mean4(p0, p1, p2, p3) -> np.ndarray:
    """(p0 + p1 + p2 + p3 + 2) >> 2 in every byte: with A, B the pair means rounded down and x, y their
    lost bits, C = floor((A + B) / 2) and z its lost bit, the mean rounded half up is C + (z | (x & y))."""
    a = _average(p0, p1, np.empty_like(p0))
    b = _average(p2, p3, np.empty_like(p2))
    x, y = p0 ^ p1, p2 ^ p3
    x &= y
    z = a ^ b
    z |= x
    z &= _LOW_BITS
    _average(a, b, a)
    a += z  # never carries: the mean of bytes is at most 255
    return a


def box4(w: np.ndarray) -> np.ndarray:
    """Pillow's box 4x downsample of (H, W) uint32 words, H and W multiples of 4: (H / 4, W / 4) words."""
    rows = _mean4(w[:, 0::4], w[:, 1::4], w[:, 2::4], w[:, 3::4])
    return _mean4(rows[0::4], rows[1::4], rows[2::4], rows[3::4])


def area_downsample(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-average (box filter) ``image`` (H, W, 3) uint8 or (H, W) float to ``size`` (h, w)."""
    h, w = size
    if image.dtype == np.uint8:
        return np.asarray(Image.fromarray(image).resize((w, h), Image.BOX))
    return np.asarray(Image.fromarray(image.astype(np.float32), mode="F").resize((w, h), Image.BOX))


def area_downsample_rgba(rgba: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The area average of ``rgba[..., :3]`` for a (H, W, 4) uint8 C-contiguous frame: the
    same bytes, a few times faster, because Pillow keeps 4-byte pixels as they are."""
    h, w = size
    big_h, big_w = rgba.shape[:2]
    if (big_h, big_w) == (4 * h, 4 * w):  # the default 240x320 -> 60x80: Pillow's box, byte for byte
        small = box4(words(rgba))
        return np.ascontiguousarray(small.view(np.uint8).reshape(h, w, 4)[..., :3])
    img = Image.frombuffer("RGBX", (big_w, big_h), rgba, "raw", "RGBX", 0, 1)
    return np.ascontiguousarray(np.asarray(img.resize((w, h), Image.BOX))[..., :3])


def nearest_downsample(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Pick pixels as ``cv2.resize(image, (w, h), interpolation=cv2.INTER_NEAREST)`` does.

    Output pixel (i, j) is source pixel (floor(i * H / h), floor(j * W / w)): for 240x320 to
    60x80, rows 0, 4, ..., 236 and columns 0, 4, ..., 316 (docs/authors_pipeline.md). Any
    (H, W[, C]) array; no pixel mixes two source pixels.
    """
    big_h, big_w = image.shape[:2]
    h, w = size
    rows = np.floor(np.arange(h) * (big_h / h)).astype(int)
    cols = np.floor(np.arange(w) * (big_w / w)).astype(int)
    return image[rows][:, cols]


def area_coverage(mask: np.ndarray, size=(60, 80)) -> np.ndarray:
    """The share of each output pixel a full-size (H, W) bool mask covers: (h, w) float32 in [0, 1].

    The kit's ground truth is body where this is >= 0.5 (:func:`bodyimage_lite.masks.true_mask`); a
    render's segmentation goes through it as :func:`bodyimage_lite.masks.segment_coverage`.
    """
    big_h, big_w = mask.shape
    h, w = size
    fh, fw = big_h // h, big_w // w
    exact = big_h == fh * h and big_w == fw * w and fh * fw <= 128 and not (fh & (fh - 1) or fw & (fw - 1))
    if mask.dtype == bool and (fh, fw) == (4, 4) and exact and mask.flags.c_contiguous:
        # The default 240x320 -> 60x80: a uint32 word holds a block row's 4 pixels (bytes of 0 or 1);
        # multiplying by 0x01010101 sums them into its top byte. The same counts as the path below.
        rows = (mask.view(np.uint32) * np.uint32(0x01010101)) >> np.uint32(24)
        return rows.reshape(h, 4, w).sum(1, dtype=np.uint32).astype(np.float32) / np.float32(16)
    if mask.dtype == bool and exact:
        # Powers-of-two blocks: Pillow's 8-bit box filter counts a block's pixels exactly when each
        # pixel is worth fh * fw, and count / (fh * fw) is exact in float32: the same numbers as
        # the float path below, three times faster (data synthesis does this for every object).
        worth = np.multiply(mask, fh * fw, dtype=np.uint8)
        img = Image.frombuffer("L", (big_w, big_h), worth, "raw", "L", 0, 1)
        return np.asarray(img.resize((w, h), Image.BOX)).astype(np.float32) / np.float32(fh * fw)
    return np.clip(area_downsample(mask.astype(np.float32), size), 0.0, 1.0)
