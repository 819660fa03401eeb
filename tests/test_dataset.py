import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bodyimage_lite.backgrounds import make_backgrounds
from bodyimage_lite.config import SettingError
from bodyimage_lite.dataset import (
    Dataset,
    DatasetError,
    composite,
    generate_arrays,
    generate_dataset,
    load_dataset,
    parse_size,
    sample_rng,
    save_dataset,
    synthesize,
)
from bodyimage_lite.pixels import area_coverage, area_downsample, nearest_downsample


def test_contents_shapes_and_metadata(small_dataset):
    ds = small_dataset
    assert len(ds) == 48 and ds.size == (60, 80)
    assert ds.motor.dtype == np.float64 and ds.images.dtype == np.uint8 and ds.clean.dtype == np.uint8
    assert ds.coverage.dtype == np.float32 and ds.coverage.min() >= 0 and ds.coverage.max() <= 1
    assert ds.meta["joint_names"] == ["RShoulderPitch", "RShoulderRoll", "RElbowRoll", "RElbowYaw"]
    assert ds.meta["seed"] == 7 and ds.meta["backgrounds"] == "mixed" and "pybullet" in ds.meta["versions"]
    # Where there is no body, the clean render is the wall's green; where the composite differs from it, a background.
    empty = ds.coverage == 0
    assert (ds.clean[empty][:, [0, 2]] == 0).all()
    full = ds.coverage == 1
    np.testing.assert_array_equal(ds.images[full], ds.clean[full])


def test_identical_whatever_the_worker_count(tmp_path):
    a = generate_dataset(tmp_path / "a.npz", n=12, seed=3, workers=1, progress=False)
    b = generate_dataset(tmp_path / "b.npz", n=12, seed=3, workers=2, progress=False)
    assert a.read_bytes() == b.read_bytes()
    c = generate_arrays(12, seed=4, workers=1, progress=False)
    assert not np.array_equal(c["motor"], load_dataset(a).motor)


def test_area_downsampling_is_an_exact_box_average():
    img = np.zeros((240, 320, 3), np.uint8)
    img[:4, :4] = 255  # one output pixel fully white
    img[4:8, :2] = 255  # the next one half white
    small = area_downsample(img, (60, 80))
    assert small[0, 0, 0] == 255 and small[1, 0, 0] in (127, 128) and small[2:, :].max() == 0
    cov = area_downsample(np.pad(np.ones((2, 4), np.float32), ((0, 238), (0, 316))), (60, 80))
    assert cov[0, 0] == pytest.approx(0.5)


def test_truncated_and_foreign_files_are_explained(small_dataset_path, tmp_path):
    cut = tmp_path / "cut.npz"
    cut.write_bytes(small_dataset_path.read_bytes()[: small_dataset_path.stat().st_size // 2])
    with pytest.raises(DatasetError, match="truncated"):
        load_dataset(cut)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(DatasetError, match="lacks motor"):
        load_dataset(foreign)
    with pytest.raises(DatasetError, match=r"does not exist.*bodyimage generate"):
        load_dataset(tmp_path / "missing.npz")
    ds = load_dataset(small_dataset_path)
    arrays = {
        "motor": ds.motor,
        "images": ds.images[:, :30],
        "clean": ds.clean,
        "coverage": ds.coverage,
        "meta": ds.meta,
    }
    save_dataset(arrays, tmp_path / "shape.npz")
    with pytest.raises(
        DatasetError, match=r"images is uint8\(48, 30, 80, 3\), expected uint8\(48, 60, 80, 3\)"
    ):
        load_dataset(tmp_path / "shape.npz")


def test_bad_arguments():
    with pytest.raises(ValueError, match="HEIGHTxWIDTH"):
        parse_size("sixty")
    with pytest.raises(ValueError, match="between 1x1 and the camera's 240x320"):
        parse_size("480x640")
    with pytest.raises(ValueError, match="at least 1"):
        generate_arrays(0)


def _wait_for_progress(proc, min_samples=16, timeout=120):
    """Read the tqdm bar on stderr until at least ``min_samples`` samples are done; return what was read."""
    seen, start = "", time.time()
    while time.time() - start < timeout:
        chunk = os.read(proc.stderr.fileno(), 4096).decode(errors="replace")
        if not chunk:
            break
        seen += chunk
        done = [int(m) for m in re.findall(r"\| *(\d+)/\d+ \[", seen)]
        if done and max(done) >= min_samples:
            return seen
    raise AssertionError(f"generation did not get going: {seen[-300:]}")


def _as_from_a_terminal():
    # A job started in the background of a script inherits SIGINT ignored; a user's Ctrl-C comes
    # to a foreground process, so restore the default before Python starts.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_cli_generate_and_interrupt_leave_no_partial_file(tmp_path):
    out = tmp_path / "big.npz"
    cmd = [
        sys.executable,
        "-m",
        "bodyimage_lite.cli",
        "generate",
        "--n",
        "5000",
        "--seed",
        "0",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(cmd + ["--workers", "2"], stderr=subprocess.PIPE, preexec_fn=_as_from_a_terminal)
    _wait_for_progress(proc)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1].decode(errors="replace")
    assert proc.returncode == 130, err[-500:]
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
    # kill -9: the temporary file may stay, but never under the final name.
    proc = subprocess.Popen(cmd + ["--workers", "1"], stderr=subprocess.PIPE)
    _wait_for_progress(proc)
    proc.kill()
    proc.wait()
    assert not out.exists()


def _generate(*args: str) -> subprocess.CompletedProcess:
    """``bodyimage generate ARGS`` as a user runs it."""
    cmd = [sys.executable, "-m", "bodyimage_lite.cli", "generate", *args]
    return subprocess.run(cmd, capture_output=True, text=True)


def test_cli_generate_small_set_and_errors(tmp_path):
    out = tmp_path / "s.npz"
    r = _generate(
        "--n",
        "4",
        "--seed",
        "2",
        "--out",
        str(out),
        "--size",
        "30x40",
        "--backgrounds",
        "rooms",
        "--workers",
        "1",
    )
    assert r.returncode == 0, r.stderr
    ds = load_dataset(out)
    assert ds.size == (30, 40) and ds.meta["backgrounds"] == "rooms"
    r = _generate("--n", "4", "--out", str(out), "--backgrounds", str(tmp_path / "nope"))
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr
    r = _generate("--n", "4", "--out", str(tmp_path / "x.npy"))
    assert r.returncode == 2 and ".npz" in r.stderr


def test_nearest_downsample_picks_pixels_as_cv2_inter_nearest():
    """cv2.resize(frame, (80, 60), interpolation=cv2.INTER_NEAREST) takes rows 0, 4, ..., 236 and
    columns 0, 4, ..., 316 of a 240x320 frame (checked against cv2 once; cv2 is not a dependency)."""

    frame = np.arange(240 * 320).reshape(240, 320)
    small = nearest_downsample(frame, (60, 80))
    np.testing.assert_array_equal(small // 320, np.repeat(np.arange(0, 240, 4)[:, None], 80, 1))
    np.testing.assert_array_equal(small % 320, np.repeat(np.arange(0, 320, 4)[None, :], 60, 0))
    odd = nearest_downsample(np.arange(10 * 7).reshape(10, 7), (4, 3))  # floor(i * 10 / 4), floor(j * 7 / 3)
    np.testing.assert_array_equal(odd // 7, [[0] * 3, [2] * 3, [5] * 3, [7] * 3])
    np.testing.assert_array_equal(odd[0] % 7, [0, 2, 4])


def test_paper_pipeline_has_no_mixed_pixel_and_its_mask_is_the_non_green_pixels():
    kit = generate_arrays(6, seed=3, workers=1, progress=False)
    paper = generate_arrays(6, seed=3, workers=1, progress=False, pipeline="paper")
    assert paper["meta"]["pipeline"] == "paper" and kit["meta"]["pipeline"] == "kit"
    np.testing.assert_array_equal(kit["motor"], paper["motor"])  # the same postures and backgrounds
    cov, clean = paper["coverage"], paper["clean"]
    assert set(np.unique(cov)) <= {0.0, 1.0}  # every pixel all arm or all background
    assert ((kit["coverage"] > 0) & (kit["coverage"] < 1)).any()  # the kit's outline pixels mix
    wall = clean[cov == 0]
    assert len(np.unique(wall.reshape(-1, 3), axis=0)) == 1  # the lit wall is one exact green
    non_green = (clean != wall[0]).any(-1)
    np.testing.assert_array_equal(non_green, cov == 1)  # body mask == the non-green pixels
    np.testing.assert_array_equal(paper["images"][cov == 1], clean[cov == 1])  # arm pixels kept as rendered


def test_unknown_pipeline_is_refused():
    with pytest.raises(SettingError, match="pipeline must be one of kit, paper"):
        generate_arrays(2, pipeline="cv2")


def test_the_fast_composite_and_downsample_are_the_plain_ones(scene):
    """synthesize works on pybullet's 4-byte pixels for speed; the bytes must be the plain path's."""

    mixed = make_backgrounds("mixed")  # views of 4-byte pixels: composited a pixel at a time

    def plain(rng):  # a plain (H, W, 3) array: composited channel by channel
        return np.ascontiguousarray(mixed(rng))

    motors = ([0.2, -0.6, 0.8, 0.3], [0.0, -0.5, 0.5, 0.0], [-0.3, -0.9, 0.2, 0.7])
    for index, (motor, source) in enumerate(zip(motors * 2, [mixed] * 3 + [plain] * 3)):
        s = synthesize(scene, source, np.array(motor), sample_rng(3, index))
        assert s["mask"].sum() > 500 and not s["mask"].all()  # the arm in view, the background around it
        np.testing.assert_array_equal(
            s["clean"], area_downsample(np.ascontiguousarray(s["render"]), (60, 80))
        )
        plain = area_downsample(composite(s["render"], s["mask"], s["background"]), (60, 80))
        np.testing.assert_array_equal(s["image"], plain)


def test_area_coverage_is_the_float_box_filter_at_every_size():
    """The fast 8-bit count (blocks of powers of two) and the float path give the same numbers."""

    rng = np.random.default_rng(0)
    for size in [(60, 80), (120, 160), (30, 40), (48, 64), (80, 80)]:  # the last two: the float path
        for p in (0.01, 0.5, 0.99):
            mask = rng.random((240, 320)) < p
            plain = np.clip(area_downsample(mask.astype(np.float32), size), 0.0, 1.0)
            fast = area_coverage(mask, size)
            assert fast.dtype == np.float32 and fast.shape == size
            np.testing.assert_array_equal(fast, plain)


def test_halved_averages_each_two_by_two_block():
    n, h, w = 2, 4, 6
    images = np.zeros((n, h, w, 3), np.uint8)
    images[0, :2, :2] = [[[10, 0, 255]], [[11, 0, 255]]]  # block (0, 0): two rows of 10, two of 11
    images[1, 2:, 4:] = 255
    images[1, 2, 4] = 0  # block (1, 2) of sample 1: 255, 255, 255, 0
    coverage = np.zeros((n, h, w), np.float32)
    coverage[0, :2, :2] = [[1.0, 0.5], [0.0, 0.5]]
    ds = Dataset(np.zeros((n, 4), np.float32), images, images.copy(), coverage, {"seed": 3})
    half = ds.halved()
    assert half.size == (2, 3) and half.meta["halved_from"] == [4, 6] and half.meta["seed"] == 3
    assert half.images[0, 0, 0].tolist() == [11, 0, 255]  # 10.5 rounds half up
    assert half.images[1, 1, 2].tolist() == [191, 191, 191]  # 765 / 4 = 191.25
    assert half.images[1, 0, 0].tolist() == [0, 0, 0] and half.clean.dtype == np.uint8
    assert half.coverage[0, 0, 0] == 0.5 and half.coverage.sum() == 0.5
    assert half.true_mask()[0, 0, 0] and half.true_mask().sum() == 1  # ground truth: coverage >= 0.5
    with pytest.raises(ValueError, match="only an even image size can be halved; this data set's is 3x6"):
        Dataset(ds.motor, images[:, :3], images[:, :3], coverage[:, :3], {}).halved()
