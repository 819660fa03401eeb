"""Backgrounds that replace the green wall: the more variable per pixel, the better the method works.

Three sources, each a callable ``source(rng) -> (240, 320, 3) uint8``:

- :class:`FolderBackgrounds`: a folder of the user's own images (the paper's setting);
- :class:`PhotoBackgrounds`: real photographs that installed packages already ship
  (scikit-learn's, scikit-image's and matplotlib's sample images), randomly cropped,
  scaled, flipped and colour-jittered;
- :class:`RoomBackgrounds`: procedurally drawn office-like rooms (bright walls and windows
  above a darker floor, doors, shelves, desks, posters, lamps).

:class:`MixedBackgrounds` (the default) draws from photos and rooms half and half.
Everything is vectorised numpy or Pillow; a whole background costs one to two milliseconds.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib
import numpy as np
import skimage.data
import sklearn.datasets
from PIL import Image, ImageFilter

from bodyimage_lite import pixels
from bodyimage_lite.config import SettingError
from bodyimage_lite.pixels import area_downsample

H, W = 240, 320  # the camera's frame, where compositing happens
# Backgrounds are drawn at half resolution, then smoothly upscaled: the data are area-averaged
# down to 60x80 anyway, and this keeps a background at one to two milliseconds.
DRAW_H, DRAW_W = 120, 160
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg"}


def _to_rgb_array(img: Image.Image, max_side: int = 640) -> np.ndarray:
    """Any PIL image (grey, RGBA, palette, 16-bit) -> (h, w, 3) uint8, long side at most max_side."""
    if img.mode in ("I;16", "I;16B", "I;16L", "I"):
        a = np.asarray(img, dtype=np.float64)
        a = (255 * (a - a.min()) / max(a.max() - a.min(), 1)).astype(np.uint8)
        img = Image.fromarray(a)
    if img.mode in ("RGBA", "LA", "P", "PA"):
        img = img.convert("RGBA")
        white = Image.new("RGBA", img.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, img)
    img = img.convert("RGB")
    scale = max_side / max(img.size)
    if scale < 1:
        img = img.resize(
            (max(1, round(img.width * scale)), max(1, round(img.height * scale))), Image.BILINEAR
        )
    return np.asarray(img, dtype=np.uint8)


def upscale(img: np.ndarray) -> np.ndarray:
    """(120, 160, 3) uint8 drawing -> (240, 320, 3) uint8 camera frame: Pillow's bilinear resize, byte for
    byte, in under two thirds of its time.

    The frame is a view of 4-byte pixels (Pillow's own layout; :func:`rgbx_frame` gives them back), which
    the data synthesis composites without repacking (``dataset.synthesize``).
    """
    h, w = img.shape[:2]
    four = np.empty((h, w, 4), np.uint8)
    four[..., :3] = img
    four[..., 3] = 255
    frame = np.empty((2 * h, 2 * w, 4), np.uint8)
    pixels.double(pixels.double(pixels.words(four), 1), 0, out=pixels.words(frame))
    return frame[..., :3]


def rgbx_frame(background: np.ndarray) -> np.ndarray | None:
    """The (H, W, 4) uint8 pixels whose first three channels a background from :func:`upscale` is, or None
    for any other (H, W, 3) array (a user's source, a copy)."""
    base = background.base
    if (
        isinstance(base, np.ndarray)
        and base.shape == background.shape[:2] + (4,)
        and base.dtype == np.uint8
        and base.flags.c_contiguous
        and background.__array_interface__["data"][0] == base.__array_interface__["data"][0]
    ):
        return base
    return None


def random_view(photo, rng: np.random.Generator, min_scale: float = 0.25) -> np.ndarray:
    """A random 4:3 crop of ``photo`` (h, w, 3) uint8 (or the same as a PIL image), resized to
    (120, 160, 3), maybe flipped."""
    img = photo if isinstance(photo, Image.Image) else Image.fromarray(photo)
    w, h = img.size
    # Largest 4:3 window that fits, then a random fraction of it.
    full_w = min(w, h * 4 / 3)
    s = np.sqrt(rng.uniform(min_scale, 1.0))
    cw = max(4.0, full_w * s)
    ch = cw * 3 / 4
    x0 = rng.uniform(0, w - cw)
    y0 = rng.uniform(0, h - ch)
    out = np.asarray(img.resize((DRAW_W, DRAW_H), Image.BILINEAR, box=(x0, y0, x0 + cw, y0 + ch)))
    if rng.random() < 0.5:
        out = out[:, ::-1]
    return out


def jitter_colour(img: np.ndarray, rng: np.random.Generator, strength: float = 1.0) -> np.ndarray:
    """Random brightness, contrast, per-channel gain and a lighting gradient; (H, W, 3) uint8 -> same."""
    x = img.astype(np.float32) / 255.0
    gain = rng.uniform(1 - 0.25 * strength, 1 + 0.25 * strength, size=3).astype(np.float32)
    contrast = np.float32(rng.uniform(1 - 0.4 * strength, 1 + 0.3 * strength))
    brightness = np.float32(rng.uniform(-0.25, 0.25) * strength)
    mean = x.mean()
    x = (x - mean) * contrast + mean + brightness
    # A linear lighting gradient in a random direction, as from a window on one side.
    h, w = x.shape[:2]
    angle = rng.uniform(0, 2 * np.pi)
    yy = np.linspace(-1, 1, h, dtype=np.float32)[:, None]
    xx = np.linspace(-1, 1, w, dtype=np.float32)[None, :]
    ramp = (np.cos(angle) * xx + np.sin(angle) * yy) * np.float32(rng.uniform(0, 0.25) * strength)
    x = x * gain + ramp[..., None]
    return _to_uint8(x)


def _to_uint8(x: np.ndarray) -> np.ndarray:
    """float32 in [0, 1] (clipped) -> uint8, rounded; ``x`` is overwritten."""
    np.clip(x, 0, 1, out=x)
    x *= 255
    x += 0.5
    return x.astype(np.uint8)


def package_photos() -> list[tuple[str, np.ndarray]]:
    """Real photographs shipped inside installed packages: [(name, (h, w, 3) uint8), ...]."""
    paths: list[Path] = []
    sk_names = [
        "astronaut.png",
        "brick.png",
        "camera.png",
        "chelsea.png",
        "coffee.png",
        "coins.png",
        "color.png",
        "grass.png",
        "gravel.png",
        "hubble_deep_field.jpg",
        "ihc.png",
        "moon.png",
        "motorcycle_left.png",
        "motorcycle_right.png",
        "page.png",
        "retina.jpg",
        "rocket.jpg",
        "text.png",
        "horse.png",
        "cell.png",
        "microaneurysms.png",
    ]
    skdir = Path(skimage.data.__file__).parent
    paths += [skdir / n for n in sk_names]
    paths += sorted((Path(sklearn.datasets.__file__).parent / "images").glob("*.jpg"))
    paths.append(Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg")
    photos = []
    for p in paths:
        if p.exists():
            with Image.open(p) as img:
                photos.append((p.name, _to_rgb_array(img, max_side=400)))
    if len(photos) < 5:
        raise RuntimeError("fewer than 5 sample photographs found in scikit-image/scikit-learn/matplotlib")
    return photos


class PhotoBackgrounds:
    """Random views of a pool of photographs, with colour and brightness jitter."""

    name = "photos"

    def __init__(self, photos: list[np.ndarray] | None = None):
        photos = photos if photos is not None else [a for _, a in package_photos()]
        # Kept as PIL images, converted once: converting a photo costs as much as the crop itself.
        self._images = [Image.fromarray(p) for p in photos]

    @property
    def photos(self) -> list[np.ndarray]:
        """The pool, (h, w, 3) uint8 arrays (copies)."""
        return [np.asarray(img) for img in self._images]

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        photo = self._images[rng.integers(len(self._images))]
        return upscale(jitter_colour(random_view(photo, rng), rng))


class FolderBackgrounds(PhotoBackgrounds):
    """The user's own images (png or jpg, any size or mode); unreadable files are skipped with a warning."""

    name = "folder"

    def __init__(self, folder, augment: bool = True):
        folder = Path(folder)
        if not folder.is_dir():
            raise ValueError(
                f"background folder {folder} does not exist; give a folder of .png or .jpg images"
            )
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise ValueError(f"background folder {folder} holds no .png or .jpg image")
        photos, skipped = [], []
        for p in files:
            try:
                with Image.open(p) as img:
                    photos.append(_to_rgb_array(img))
            except Exception:  # PIL raises several kinds for broken files
                skipped.append(p.name)
        if skipped:
            warnings.warn(
                f"skipped {len(skipped)} unreadable image(s) in {folder}: {', '.join(skipped)}", stacklevel=2
            )
        if not photos:
            raise ValueError(f"none of the {len(files)} images in {folder} could be read")
        super().__init__(photos)
        self.folder = folder
        self.augment = augment

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        photo = self._images[rng.integers(len(self._images))]
        if not self.augment:
            return np.asarray(photo.resize((W, H), Image.BILINEAR))
        return upscale(jitter_colour(random_view(photo, rng, min_scale=0.5), rng, strength=0.5))


def _rect(canvas: np.ndarray, y0, y1, x0, x1, colour) -> None:
    h, w = canvas.shape[:2]
    # Python's min/max, not np.clip: the same numbers, at a tenth of the cost per call.
    y0, y1 = int(min(max(y0, 0), h)), int(min(max(y1, 0), h))
    x0, x1 = int(min(max(x0, 0), w)), int(min(max(x1, 0), w))
    if y1 > y0 and x1 > x0:
        canvas[y0:y1, x0:x1] = colour


class RoomBackgrounds:
    """Procedural office-like rooms, drawn at 120x160 and upscaled to 240x320.

    Statistically brighter above a random horizon (walls, windows) and darker below (floor),
    like the office images the paper used.
    """

    name = "rooms"
    h, w = DRAW_H, DRAW_W
    # Pixel coordinates, made once (every room uses the same grid).
    _yy, _xx = np.mgrid[0:DRAW_H, 0:DRAW_W].astype(np.float32)
    _grad_x, _grad_y = _xx / DRAW_W - 0.5, _yy / DRAW_H - 0.5

    def __init__(self, floor=(0.1, 0.5), horizon=(0.35, 0.85)):
        # floor: the range of the floor's colour channels; horizon: of the horizon's height (share of
        # the image from the top). ``rooms-varied`` widens both so that no part of the image is
        # predictable from nothing (docs/fidelity.md: the default's floor is, at T >= 0.12).
        self.floor, self.horizon = tuple(floor), tuple(horizon)
        if self.floor != (0.1, 0.5) or self.horizon != (0.35, 0.85):
            self.name = "rooms-varied"

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        h, w = self.h, self.w
        u = rng.uniform
        wall = u(0.55, 0.95, 3) * u(0.8, 1.0)
        floor = u(*self.floor, 3) * u(0.5, 1.0)
        horizon = int(h * u(*self.horizon))
        img = np.empty((h, w, 3), np.float32)
        img[:horizon] = wall
        img[horizon:] = floor
        # A side wall in perspective: a darker vertical band.
        if rng.random() < 0.5:
            x = int(u(0, w))
            side = slice(0, x) if rng.random() < 0.5 else slice(x, w)
            img[:horizon, side] *= u(0.6, 0.95)
        for _ in range(rng.integers(0, 3)):  # windows: bright, with mullions
            x0, y0 = u(0, w), u(0, horizon * 0.5)
            ww, wh = u(15, 60), u(15, 50)
            _rect(img, y0, y0 + wh, x0, x0 + ww, u(0.85, 1.0, 3))
            _rect(img, y0, y0 + wh, x0 + ww / 2 - 1, x0 + ww / 2 + 1, wall * 0.7)
        for _ in range(rng.integers(0, 2)):  # doors: from the floor up
            x0, dw = u(0, w), u(20, 40)
            _rect(img, horizon - u(50, 90), horizon, x0, x0 + dw, u(0.2, 0.7, 3))
        for _ in range(rng.integers(0, 3)):  # shelves: a dark frame with coloured rows of books
            x0, sw, sh = u(0, w), u(20, 50), u(30, 70)
            top = horizon - sh
            _rect(img, top, horizon, x0, x0 + sw, u(0.15, 0.4, 3))
            for k in range(1, 5):
                y = top + k * sh / 5
                _rect(img, y - sh / 5 + 2, y, x0 + 2, x0 + sw - 2, u(0.1, 0.9, 3))
        for _ in range(rng.integers(0, 3)):  # desks: a top and legs near the horizon
            x0, dw, y = u(-20, w), u(30, 80), horizon + u(-10, 20)
            col = u(0.3, 0.7, 3) * np.array([1.0, 0.8, 0.6])
            _rect(img, y - 4, y, x0, x0 + dw, col)
            _rect(img, y, y + u(10, 30), x0 + 2, x0 + 5, col * 0.6)
            _rect(img, y, y + u(10, 30), x0 + dw - 5, x0 + dw - 2, col * 0.6)
        for _ in range(rng.integers(0, 4)):  # posters: saturated rectangles on the wall
            x0, y0 = u(0, w), u(0, max(horizon - 20, 1))
            _rect(img, y0, y0 + u(8, 30), x0, x0 + u(8, 25), u(0, 1, 3))
        yy, xx = self._yy, self._xx
        for _ in range(rng.integers(0, 3)):  # lamps: soft bright spots
            cy, cx, r = u(0, horizon), u(0, w), u(5, 25)
            glow = np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * r * r))
            img += (glow * u(0.2, 0.6))[..., None]
        # Texture: low-frequency noise, and a lighting gradient.
        noise = rng.normal(0, 1, (h // 8, w // 8)).astype(np.float32)
        noise = np.asarray(Image.fromarray(noise).resize((w, h), Image.BICUBIC))
        img += (noise * u(0.0, 0.06))[..., None]
        img += rng.normal(0, u(0.0, 0.03), (h, w, 1)).astype(np.float32)
        grad = u(-0.3, 0.3) * self._grad_x + u(-0.2, 0.2) * self._grad_y
        img *= (1 + grad)[..., None] * u(0.7, 1.2)
        out = Image.fromarray(_to_uint8(img))
        radius = u(0, 1.0)
        if radius > 0.15:
            out = out.filter(ImageFilter.GaussianBlur(radius))
        arr = np.asarray(out)
        return upscale(arr[:, ::-1] if rng.random() < 0.5 else arr)


class MixedBackgrounds:
    """The default: photos and rooms, half and half."""

    name = "mixed"

    def __init__(self, rooms=None):
        self.photos = PhotoBackgrounds()
        self.rooms = rooms or RoomBackgrounds()
        if rooms is not None:
            self.name = f"mixed-{rooms.name.split('-', 1)[-1]}"

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        return self.photos(rng) if rng.random() < 0.5 else self.rooms(rng)


# Beyond the default (a candidate of docs/fidelity.md): rooms whose floor and horizon vary widely.
VARIED = ("rooms-varied", "mixed-varied")
VARIED_ROOMS = ((0.05, 0.95), (0.15, 1.0))


# The named sources, in the order the command line lists them (or a folder of images).
SOURCES = ("mixed", "photos", "rooms", *reversed(VARIED))


def make_backgrounds(spec: str = "mixed"):
    """One of :data:`SOURCES` or a folder path -> a source."""
    if spec == "mixed":
        return MixedBackgrounds()
    if spec == "photos":
        return PhotoBackgrounds()
    if spec == "rooms":
        return RoomBackgrounds()
    if spec in VARIED:
        rooms = RoomBackgrounds(*VARIED_ROOMS)
        return rooms if spec == "rooms-varied" else MixedBackgrounds(rooms)
    if Path(spec).exists() or "/" in spec or "\\" in spec:
        return FolderBackgrounds(spec)
    raise ValueError(f"unknown backgrounds {spec!r}: use {', '.join(SOURCES)}, or a folder of images")


def background_samples(spec: str = "mixed", n: int = 2000, size=(60, 80), seed: int = 0) -> np.ndarray:
    """``n`` backgrounds of a source, area-averaged to ``size``: (n, h, w, 3) float32 in [0, 1].

    Their per-component standard deviation (``.std(0)``) is what the method needs to be high.
    """
    if int(n) < 1:
        raise SettingError(f"n must be at least 1 background; got {n}", "n")
    source = make_backgrounds(spec)
    rng = np.random.default_rng(seed)
    return np.stack([area_downsample(source(rng), size) for _ in range(n)]).astype(np.float32) / 255.0
