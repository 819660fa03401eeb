"""The explorer's network without torch (bodyimage_lite.numpy_net): the same weights as torch reads,
the same ŝ and ê to within float32 rounding, a foreign or damaged file refused; and the explorer's
kernel (``import bodyimage_lite.explorer.app``) imports no torch at all."""

from __future__ import annotations

import collections
import subprocess
import sys
import zipfile

import numpy as np
import pytest
import torch

from bodyimage_lite import datafile, dataset, numpy_net, runfiles, runs
from bodyimage_lite.config import ModelConfig
from bodyimage_lite.explorer import MotorExplorer, app
from bodyimage_lite.inference import predict
from bodyimage_lite.model import BodyImageNet, count_parameters

SHIPPED = runs.PRETRAINED / "model.pt"
HEAD = runs.PRETRAINED / "scenarios" / "head" / "model.pt"
# float32 rounding: a 3x3 convolution sums 288 products, in another order than torch's kernels
ATOL = 1e-5


def _shipped_models():
    return [p for p in (SHIPPED, HEAD) if p.exists()]


@pytest.mark.parametrize("path", _shipped_models(), ids=lambda p: p.parent.name)
def test_the_weights_read_without_torch_are_torchs_bit_for_bit(path):
    payload = torch.load(path, map_location="cpu", weights_only=True)
    config, weights, extra = numpy_net.read_model_file(path)
    assert config == ModelConfig(**payload["model_config"]) and extra == payload["extra"]
    assert weights.keys() == payload["state_dict"].keys()
    for k, v in payload["state_dict"].items():
        assert weights[k].dtype == np.float32 and np.array_equal(weights[k], v.numpy()), k
    net = numpy_net.NumpyNet(config, weights)
    assert net.n_parameters == count_parameters(runs.load_model(path)[0])
    if path == SHIPPED:
        assert net.n_parameters == 162_918


@pytest.mark.parametrize("path", _shipped_models(), ids=lambda p: p.parent.name)
def test_numpy_predicts_what_torch_does_on_the_shipped_models(path):
    model, _ = runs.load_model(path)
    net, _ = numpy_net.load(path)
    motors = net.arm.sample(np.random.default_rng(0), 24)
    motors[0] = net.arm.denormalise(np.zeros(net.arm.n_joints))  # the reference posture
    for clip in (True, False):
        s_t, e_t = predict(model, motors, clip=clip)
        s_n, e_n = numpy_net.predict(net, motors, clip=clip)
        assert s_n.shape == s_t.shape == (24, 60, 80, 3) and s_n.dtype == e_n.dtype == np.float32
        np.testing.assert_allclose(s_n, s_t, rtol=0, atol=ATOL)
        np.testing.assert_allclose(e_n, e_t, rtol=0, atol=ATOL)
        assert (e_n >= 0).all() and (not clip or (s_n.min() >= 0 and s_n.max() <= 1))
    # a batch gives what one posture at a time gives
    one = np.concatenate([numpy_net.predict(net, m[None], batch_size=1)[1] for m in motors[:5]])
    np.testing.assert_allclose(one, e_n[:5], rtol=0, atol=1e-6)


@pytest.mark.parametrize("size", [(60, 80), (30, 40)])
def test_numpy_predicts_what_torch_does_for_other_sizes_and_filters(size):
    torch.manual_seed(1)
    model = BodyImageNet(ModelConfig(height=size[0], width=size[1], filters=8)).eval()
    net = numpy_net.as_numpy_net(model)
    assert numpy_net.as_numpy_net(net) is net
    motors = net.arm.sample(np.random.default_rng(2), 9)
    for a, b in zip(numpy_net.predict(net, motors), predict(model, motors)):
        assert a.shape == (9, *size, 3)
        np.testing.assert_allclose(a, b, rtol=0, atol=ATOL)


def test_the_explorer_predicts_with_numpy_what_torch_would(tmp_path):
    torch.manual_seed(0)
    model = BodyImageNet(ModelConfig(filters=8)).eval()
    ex = MotorExplorer(model, 0.1, truth=None)
    assert isinstance(ex.net, numpy_net.NumpyNet) and ex.model is model
    ex.set_motor([0.3, -0.4, 0.6, 0.2])
    s, e = predict(model, ex.motor[None])
    np.testing.assert_allclose(ex.views()["image"], s[0], rtol=0, atol=ATOL)
    np.testing.assert_allclose(ex.views()["error"], e[0], rtol=0, atol=ATOL)
    if SHIPPED.exists():  # the app's explorer: the shipped weights, read without torch
        shipped = app.make_explorer()
        assert isinstance(shipped.model, numpy_net.NumpyNet) and shipped.is_pretrained()
        assert not ex.is_pretrained()


def test_a_damaged_or_foreign_model_file_is_refused_and_never_run(tmp_path):
    torch.manual_seed(0)
    good = runs.save_model(BodyImageNet(ModelConfig(filters=8)), tmp_path / "model.pt")
    cut = tmp_path / "cut.pt"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(runfiles.ModelFileError, match="truncated"):
        numpy_net.read_model_file(cut)
    with pytest.raises(runfiles.ModelFileError, match="does not exist"):
        numpy_net.read_model_file(tmp_path / "none.pt")
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": runfiles.MODEL_FORMAT, "x": collections.Counter("ab")}, foreign)
    with pytest.raises(runfiles.ModelFileError, match=r"collections\.Counter.*not loaded"):
        numpy_net.read_model_file(foreign)
    other = tmp_path / "other.pt"
    torch.save({"format": "something/1", "state_dict": {}}, other)
    with pytest.raises(runfiles.ModelFileError, match="format"):
        numpy_net.read_model_file(other)
    # weights of another shape than the file's own config says
    payload = torch.load(good, weights_only=True)
    payload["model_config"]["filters"] = 16
    torch.save(payload, tmp_path / "misfit.pt")
    with pytest.raises(runfiles.ModelFileError, match="do not fit"):
        numpy_net.read_model_file(tmp_path / "misfit.pt")
    with zipfile.ZipFile(good) as z:  # the file is torch's zip format, which the reader relies on
        assert any(n.endswith("/data.pkl") for n in z.namelist())


def test_the_explorers_kernel_imports_no_torch():
    """What a page's kernel runs (notebooks/explorer/app.ipynb: ``from bodyimage_lite.explorer import app``):
    no torch, nor the data sets' background libraries (docs/explorer.md)."""
    code = (
        "import sys\n"
        "from bodyimage_lite.explorer import app\n"
        "print(sorted(m for m in ('torch', 'sklearn', 'skimage', 'tqdm') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_the_torch_free_homes_are_the_ones_runs_and_dataset_use(tmp_path):
    for name in (
        *("REPO_ROOT", "PRETRAINED", "MODEL_FORMAT", "ModelFileError", "read_json", "model_path"),
        *("atomic_path", "write_text", "write_json", "write_csv", "save_npz"),
    ):
        assert getattr(runfiles, name) is getattr(runs, name), name
    assert runfiles.load_threshold is runs.load_threshold
    for name in ("Dataset", "DatasetError", "load_dataset", "sample_rng", "FORMAT", "save_dataset"):
        assert getattr(dataset, name) is getattr(datafile, name), name
