"""A data set file as the kit writes and reads it: the format, :func:`save_dataset`, the loaded
:class:`Dataset`, :func:`load_dataset` (checked), and :func:`sample_rng`, the random stream each sample draws from.

:mod:`bodyimage_lite.dataset` makes data sets (the simulator, the backgrounds, the workers) and
re-exports these names; they live here, with numpy alone, so that what only reads a data set or
regenerates its postures (the explorer's kernels: docs/explorer.md) imports neither torch nor the
backgrounds' libraries. The arrays of a sample (module docstring of :mod:`bodyimage_lite.dataset`):

- ``motor``    (N, n_joints) float64, radians, in ``meta['joint_names']``'s order (the paper's four by default);
- ``images``   (N, h, w, 3) uint8, the composite the network must predict;
- ``clean``    (N, h, w, 3) uint8, the arm over green (the image before composition);
- ``coverage`` (N, h, w) float32 in [0, 1], the fraction of each output pixel that is body.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bodyimage_lite.config import ARM, ArmConfig, SettingError, arm_for
from bodyimage_lite.masks import true_mask
from bodyimage_lite.runfiles import atomic_path

FORMAT = "bodyimage_lite.dataset/1"
KEYS = ("motor", "images", "clean", "coverage", "meta")


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of sample ``index`` in the data set of ``seed``: motor first, then background."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


@dataclass
class Dataset:
    """A loaded data set; arrays as in the module docstring, ``meta`` a dict."""

    motor: np.ndarray
    images: np.ndarray
    clean: np.ndarray
    coverage: np.ndarray
    meta: dict
    path: Path | None = None
    extra_coverage: dict = field(default_factory=dict)  # scenario objects: {"tool": (N, h, w) float32}

    def __len__(self) -> int:
        return len(self.motor)

    @property
    def size(self) -> tuple[int, int]:
        return tuple(self.images.shape[1:3])

    @property
    def arm(self) -> ArmConfig:
        """The babbled joints (names and ranges) that ``motor``'s columns hold."""
        return arm_for(self.meta.get("joint_names", ARM.joint_names))

    def subset(self, n: int) -> Dataset:
        """The first ``n`` samples (a data set of seed s and n samples is the first n of any larger one)."""
        if not 1 <= n <= len(self):
            raise SettingError(
                f"samples must be between 1 and the data set's {len(self)}; got {n}", "samples"
            )
        if n == len(self):
            return self
        meta = {**self.meta, "n": int(n), "subset_of": int(self.meta.get("n", len(self)))}
        extra = {k: v[:n] for k, v in self.extra_coverage.items()}
        return Dataset(
            self.motor[:n], self.images[:n], self.clean[:n], self.coverage[:n], meta, self.path, extra
        )

    def halved(self) -> Dataset:
        """The same samples at half the height and width (60x80 -> 30x40), each 2x2 block of pixels
        averaged: images and clean renders rounded to uint8, coverage exactly (a share of area).
        Lesson 03's five-minute run trains on it (profile ``lesson``); the rest of the kit keeps the
        paper's 60x80."""
        h, w = self.size
        if h % 2 or w % 2:
            raise SettingError(f"only an even image size can be halved; this data set's is {h}x{w}", "size")

        def half_bytes(a):  # (N, h, w, 3) uint8 -> (N, h/2, w/2, 3) uint8, the rounded 2x2 mean
            total = (
                a[:, 0::2, 0::2].astype(np.uint16) + a[:, 1::2, 0::2] + a[:, 0::2, 1::2] + a[:, 1::2, 1::2]
            )
            return ((total + 2) // 4).astype(np.uint8)

        def half_share(c):  # (N, h, w) float32 shares -> their 2x2 mean
            return ((c[:, 0::2, 0::2] + c[:, 1::2, 0::2] + c[:, 0::2, 1::2] + c[:, 1::2, 1::2]) / 4).astype(
                np.float32
            )

        meta = {**self.meta, "halved_from": [h, w]}
        extra = {k: half_share(v) for k, v in self.extra_coverage.items()}
        return Dataset(
            self.motor,
            half_bytes(self.images),
            half_bytes(self.clean),
            half_share(self.coverage),
            meta,
            self.path,
            extra,
        )

    def true_mask(self) -> np.ndarray:
        """The ground truth (N, h, w) bool: pixels at least half covered by the body
        (:func:`bodyimage_lite.masks.true_mask` of ``coverage``; the network's mask is
        :func:`bodyimage_lite.masks.body_mask`)."""
        return true_mask(self.coverage)


class DatasetError(ValueError):
    """A file is not a valid bodyimage_lite data set; the message says what is wrong."""


def load_dataset(path, arm: ArmConfig | None = None) -> Dataset:
    """Load and check a data set written by :func:`save_dataset` (``bodyimage generate``).

    ``arm``: the joints the motor states must be (default: those the data set names).
    """
    path = Path(path)
    hint = "make one with dataset.generate_dataset(path, n=8000, seed=0), or `bodyimage generate`"
    if not path.exists():
        raise DatasetError(f"data set {path} does not exist; {hint}")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in KEYS if k not in z.files]
            if missing:
                raise DatasetError(f"{path} is not a bodyimage_lite data set: it lacks {', '.join(missing)}")
            arrays = {k: z[k] for k in KEYS}
            extra = {k[: -len("_coverage")]: z[k] for k in z.files if k.endswith("_coverage")}
    except DatasetError:
        raise
    except Exception as e:  # zipfile.BadZipFile, EOFError, ValueError from a truncated entry...
        raise DatasetError(
            f"{path} cannot be read as a data set (truncated or not an .npz?): {e}; {hint}"
        ) from None
    try:
        meta = json.loads(str(arrays["meta"].reshape(-1)[0]))
    except (json.JSONDecodeError, IndexError):
        raise DatasetError(f"{path}: its metadata is not valid JSON") from None
    if meta.get("format") != FORMAT:
        raise DatasetError(f"{path}: format {meta.get('format')!r} is not {FORMAT!r}")
    n = len(arrays["motor"])
    h, w = meta["size"]
    if arm is None:
        try:
            arm = arm_for(meta.get("joint_names", ARM.joint_names))
        except SettingError as e:
            raise DatasetError(f"{path}: {e}") from None
    expected = {
        "motor": ((n, arm.n_joints), np.float64),
        "images": ((n, h, w, 3), np.uint8),
        "clean": ((n, h, w, 3), np.uint8),
        "coverage": ((n, h, w), np.float32),
    }
    expected.update({f"{k}_coverage": ((n, h, w), np.float32) for k in extra})
    arrays.update({f"{k}_coverage": v for k, v in extra.items()})
    for key, (shape, dtype) in expected.items():
        a = arrays[key]
        if a.shape != shape or a.dtype != dtype:
            raise DatasetError(f"{path}: {key} is {a.dtype}{a.shape}, expected {np.dtype(dtype)}{shape}")
    if meta.get("n") != n:
        raise DatasetError(f"{path}: metadata says {meta.get('n')} samples but it holds {n}")
    if list(meta.get("joint_names", [])) != list(arm.joint_names):
        raise DatasetError(f"{path}: joints {meta.get('joint_names')} are not {list(arm.joint_names)}")
    if not n:  # the kit never writes one (generate asks for at least one sample), and nothing can use it
        raise DatasetError(f"{path} holds no samples; {hint}")
    try:
        arm.check_motor(arrays["motor"])
    except ValueError as e:  # a NaN, an angle outside its range: not what the kit wrote
        raise DatasetError(f"{path}: {e}; the file is damaged or was not made by the kit: {hint}") from None
    return Dataset(arrays["motor"], arrays["images"], arrays["clean"], arrays["coverage"], meta, path, extra)


# Entries written without deflate (see save_dataset).
_STORED = ("images",)


def save_dataset(arrays: dict, path) -> Path:
    """Write a data set atomically (temporary name, then rename) as an uncompressed-metadata .npz.

    The zip entries carry a fixed timestamp so that the same data give the same bytes. Every array
    but the composites is deflated: ``images`` (the varied backgrounds) would shrink by only a third
    for half the time of the whole save, so it is stored as it is (np.load reads both alike).
    """
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"data sets are .npz files; got {path}")
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            for key in KEYS + tuple(sorted(k for k in arrays if k.endswith("_coverage"))):
                value = arrays[key]
                if key == "meta":
                    value = np.array(json.dumps(value, sort_keys=True))
                info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_STORED if key in _STORED else zipfile.ZIP_DEFLATED
                with zf.open(info, "w", force_zip64=True) as f:
                    np.lib.format.write_array(
                        f, value if value.ndim == 0 else np.ascontiguousarray(value), allow_pickle=False
                    )
    return path
