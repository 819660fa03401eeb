import warnings

import numpy as np
import pytest
from PIL import Image

from bodyimage_lite.backgrounds import (
    FolderBackgrounds,
    MixedBackgrounds,
    PhotoBackgrounds,
    RoomBackgrounds,
    make_backgrounds,
)


@pytest.mark.parametrize("source", [PhotoBackgrounds, RoomBackgrounds, MixedBackgrounds])
def test_sources_give_camera_frames_deterministically(source):
    src = source()
    a = src(np.random.default_rng(3))
    b = src(np.random.default_rng(3))
    assert a.shape == (240, 320, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, src(np.random.default_rng(4)))


def test_rooms_are_brighter_above_than_below():
    src = RoomBackgrounds()
    rng = np.random.default_rng(0)
    frames = np.stack([src(rng) for _ in range(200)]).astype(np.float32)
    assert frames[:, :60].mean() > frames[:, -60:].mean() + 20


def test_default_backgrounds_vary_in_every_component():
    """The method lives on background variability: every component's std >= 0.15 at 60x80."""
    src = make_backgrounds("mixed")
    rng = np.random.default_rng(0)
    small = np.stack([src(rng).reshape(60, 4, 80, 4, 3).mean((1, 3)) for _ in range(2000)]) / 255.0
    std = small.std(0)
    assert std.min() >= 0.15, f"least variable component: std {std.min():.3f}"


def test_folder_reads_any_mode_and_size_and_skips_broken_files(tmp_path):
    Image.fromarray(np.full((50, 70), 128, np.uint8)).save(tmp_path / "grey.png")
    Image.fromarray(np.zeros((300, 500, 4), np.uint8)).save(tmp_path / "rgba.png")
    Image.fromarray(np.arange(64 * 64, dtype=np.uint8).reshape(64, 64) % 16).convert("P").save(
        tmp_path / "pal.png"
    )
    Image.fromarray(np.full((480, 640, 3), 200, np.uint8)).save(tmp_path / "photo.JPG")
    (tmp_path / "broken.jpg").write_bytes(b"not an image at all")
    (tmp_path / "notes.txt").write_text("ignored")
    with pytest.warns(UserWarning, match="broken.jpg"):
        src = FolderBackgrounds(tmp_path)
    assert len(src.photos) == 4
    frame = src(np.random.default_rng(0))
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8


def test_folder_errors_are_clear(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        FolderBackgrounds(tmp_path / "nowhere")
    with pytest.raises(ValueError, match=r"holds no .png or .jpg"):
        FolderBackgrounds(tmp_path)
    (tmp_path / "bad.png").write_bytes(b"garbage")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match="could be read"):
            FolderBackgrounds(tmp_path)


def test_unknown_source_name():
    with pytest.raises(ValueError, match="use mixed, photos, rooms, mixed-varied, rooms-varied, or a folder"):
        make_backgrounds("sunset")


def test_varied_rooms_keep_the_default_and_widen_the_floor():
    """`rooms-varied` draws the same kinds of rooms with floors and horizons from wider ranges (the
    fidelity candidate); the default rooms are drawn exactly as before."""

    a, b = RoomBackgrounds(), RoomBackgrounds(floor=(0.1, 0.5), horizon=(0.35, 0.85))
    assert a.name == b.name == "rooms"
    assert np.array_equal(a(np.random.default_rng(4)), b(np.random.default_rng(4)))
    varied = make_backgrounds("rooms-varied")
    assert varied.name == "rooms-varied" and make_backgrounds("mixed-varied").name == "mixed-varied"
    assert isinstance(make_backgrounds("mixed-varied"), MixedBackgrounds)
    # The bottom rows: always a dark floor by default, anything from dark to bright when varied.
    bottom = {
        name: np.array([src(np.random.default_rng(i))[-20:].mean() for i in range(60)]) / 255
        for name, src in (("default", a), ("varied", varied))
    }
    assert bottom["default"].max() < 0.6 < bottom["varied"].max()
    assert bottom["varied"].std() > 1.5 * bottom["default"].std()
