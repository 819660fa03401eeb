"""Pillow's two resizes of the data synthesis, byte for byte, on 4-byte pixels packed in uint32 words.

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
