"""The render check: this machine's pybullet against the committed reference renders."""

import numpy as np

from bodyimage_lite import render_check


def test_this_pybullet_draws_the_reference_pixels():
    checks = render_check.check_renders()
    assert len(checks) == len(render_check.POSTURES)
    # On a build that draws other pixels this fails and says by how much (pixels, mask IoU).
    assert all(c.identical for c in checks), render_check.summary(checks)


def test_a_changed_render_is_reported_by_how_much(tmp_path):
    ref = dict(np.load(render_check.REFERENCE))
    rgb, seg = ref["rgb"].copy(), ref["seg"].copy()
    rgb[2, 100:110, 100:110] ^= 1  # 100 pixels off by one
    body = (seg[2] >= 0) & ((seg[2] & 0xFFFFFF) == int(ref["body_id"]))
    assert body.sum() > 0
    seg[2][body] = -1  # posture 2's body gone from the "reference"
    path = tmp_path / "ref.npz"
    np.savez_compressed(path, **{**ref, "rgb": rgb, "seg": seg})
    checks = render_check.check_renders(path)
    changed = checks[2]
    assert not changed.identical and changed.pixels_differing == 100 and changed.max_channel_difference == 1
    assert changed.body_mask_iou == 0.0
    assert all(c.identical for i, c in enumerate(checks) if i != 2)
    text = render_check.summary(checks)
    assert "1 of 8 postures" in text and "100 of 76800 RGB pixels differ" in text and "IoU 0.0000" in text
