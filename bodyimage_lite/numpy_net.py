"""The paper's network without torch: a model.pt read with the standard library and numpy, and its
forward pass in numpy (float32).

The explorer uses it (``bodyimage_lite.explorer``): a page's kernel then needs neither torch (about
130 MiB a process) nor torch's buffers for a batch of postures, and many more pages fit on one
server (docs/explorer.md, "Kernels on a shared machine"). Training, evaluation and the lessons keep
:class:`bodyimage_lite.model.BodyImageNet`; ``tests/test_numpy_net.py`` checks that both give the same
ŝ and ê to within float32 rounding.

- :func:`read_model_file`: (ModelConfig, weights, extra) of a file :func:`bodyimage_lite.runs.save_model`
  wrote: torch's zip format (a ``data.pkl`` naming one ``data/<key>`` entry per tensor), unpickled with
  only what a tensor needs (anything else in it is refused, never run);
- :class:`NumpyNet`: motor states in [-1, 1] -> (ŝ, ê), the layers of ``model.py``: a dense trunk
  (SELU), then per branch nearest upsampling and valid 3x3 convolutions (SELU), a final ReLU;
- :func:`as_numpy_net`: the same of a torch BodyImageNet (its weights copied once), or the net itself;
- :func:`predict`: :func:`bodyimage_lite.inference.predict`'s answer, a few postures at a time.
"""

from __future__ import annotations

import collections
import math
import pickle
import zipfile
from pathlib import Path

import numpy as np

from bodyimage_lite.config import ARM, ArmConfig, ModelConfig, arm_for
from bodyimage_lite.runfiles import ModelFileError, model_config_of, unreadable_model

# torch.nn.SELU's constants (Klambauer et al. 2017), as torch rounds them to float32.
SELU_ALPHA = np.float32(1.6732632423543772848170429916717)
SELU_SCALE = np.float32(1.0507009873554804934193349852946)

# The storages a saved tensor may name, as numpy dtypes (bfloat16 has none: such a file is refused).
_STORAGE_DTYPES = {
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "HalfStorage": np.float16,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


class _Storage:
    """A storage type named by the pickle (``torch.FloatStorage``): only its dtype matters here."""

    def __init__(self, name: str):
        self.name, self.dtype = name, np.dtype(_STORAGE_DTYPES[name])


def _rebuild_tensor(storage, offset, size, stride, *_):
    """``torch._utils._rebuild_tensor_v2``'s job: the array ``size`` at ``offset`` elements into the
    1-D ``storage``, with ``stride`` (elements); a copy of its own, in native byte order."""
    item = storage.dtype.itemsize
    view = np.lib.stride_tricks.as_strided(
        storage[offset:], shape=tuple(size), strides=tuple(s * item for s in stride)
    )
    return np.array(view, dtype=storage.dtype.newbyteorder("="))


class _Unpickler(pickle.Unpickler):
    """Unpickles a torch file's ``data.pkl``: plain containers, tensors (rebuilt as numpy arrays from
    the archive's ``data/<key>`` entries) and nothing else."""

    def __init__(self, file, archive: zipfile.ZipFile, prefix: str, byteorder: str, path):
        super().__init__(file)
        self.archive, self.prefix, self.byteorder, self.path = archive, prefix, byteorder, path

    def find_class(self, module, name):
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if module == "torch" and name in _STORAGE_DTYPES:
            return _Storage(name)
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        raise ModelFileError(
            f"{self.path} holds {module}.{name}, which a model file of the kit does not: it was not loaded"
        )

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise ModelFileError(f"{self.path}: an unknown record {pid!r} in its data.pkl; it was not loaded")
        _, storage, key, _location, numel = pid
        order = "<" if self.byteorder == "little" else ">"
        data = np.frombuffer(
            self.archive.read(f"{self.prefix}/data/{key}"), storage.dtype.newbyteorder(order)
        )
        if len(data) < numel:
            raise ModelFileError(f"{self.path}: tensor data {key} is cut short; it was not loaded")
        return data


def read_model_file(path) -> tuple[ModelConfig, dict[str, np.ndarray], dict]:
    """The model config, the weights ({name: array}, the names and shapes of the torch model's
    ``state_dict``) and the ``extra`` record of a ``model.pt`` that :func:`bodyimage_lite.runs.save_model`
    wrote, read without torch. ModelFileError when it is missing, truncated, foreign, or its weights do
    not fit its own config."""
    path = Path(path)
    if not path.exists():
        raise ModelFileError(f"model file {path} does not exist")
    try:
        with zipfile.ZipFile(path) as archive:
            pkl = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
            if len(pkl) != 1:
                raise ValueError("no data.pkl")
            prefix = pkl[0].split("/")[0]
            names = set(archive.namelist())
            order = f"{prefix}/byteorder"
            byteorder = archive.read(order).decode().strip() if order in names else "little"
            with archive.open(pkl[0]) as f:
                payload = _Unpickler(f, archive, prefix, byteorder, path).load()
    except ModelFileError:
        raise
    except Exception:  # a truncated file, not a zip, a broken pickle: never retried another way
        raise unreadable_model(path) from None
    config = model_config_of(path, payload)
    weights = {k: np.asarray(v) for k, v in payload["state_dict"].items()}
    own = weight_shapes(config)
    bad = [k for k in own if k not in weights or weights[k].shape != own[k]]
    if bad or set(weights) - set(own):
        raise ModelFileError(
            f"{path}: its weights do not fit the network described by its own config "
            f"({config}); first mismatch: {(bad or sorted(set(weights) - set(own)))[0]}"
        )
    return config, weights, payload.get("extra", {})


def seed_shape(config: ModelConfig) -> tuple[int, int, int]:
    """(3, h/5, w/5): the trunk's output as an image (3 x 12 x 16 for 60x80), as in model.py."""
    return 3, round(config.height / 5), round(config.width / 5)


def branch_sizes(config: ModelConfig) -> list[tuple[int, int]]:
    """The sizes each branch upsamples to before its three "deconvolutions" (model.Branch)."""
    h, w = config.height, config.width
    return [(h // 4 + 2, w // 4 + 2), (h // 2 + 2, w // 2 + 2), (h + 8, w + 8)]


def weight_shapes(config: ModelConfig) -> dict[str, tuple[int, ...]]:
    """{name: shape} of the torch model's ``state_dict`` for ``config`` (162,918 numbers for 60x80
    and 32 filters)."""
    f = config.filters
    shapes = {
        "trunk.0.weight": (192, config.n_motor),
        "trunk.0.bias": (192,),
        "trunk.2.weight": (math.prod(seed_shape(config)), 192),
        "trunk.2.bias": (math.prod(seed_shape(config)),),
    }
    convs = {"deconv": [(f, 3), (f, f), (f, f)], "convs": [(f // 2, f), (f // 4, f // 2), (3, f // 4)]}
    for branch in ("image_branch", "error_branch"):
        for kind, layers in convs.items():
            for i, (c_out, c_in) in enumerate(layers):
                shapes[f"{branch}.{kind}.{i}.weight"] = (c_out, c_in, 3, 3)
                shapes[f"{branch}.{kind}.{i}.bias"] = (c_out,)
    return shapes


def _selu(x: np.ndarray) -> np.ndarray:
    """torch's SELU, in place: scale * (max(0, x) + min(0, alpha * (exp(x) - 1)))."""
    neg = np.minimum(x, 0)
    np.exp(neg, out=neg)
    neg -= 1
    neg *= SELU_ALPHA
    np.maximum(x, 0, out=x)
    x += neg
    x *= SELU_SCALE
    return x


def _nearest_index(n_in: int, n_out: int) -> np.ndarray:
    """torch's "nearest" source index of each of ``n_out`` positions (float32, as torch computes it):
    floor(i * n_in / n_out), at most n_in - 1."""
    scale = np.float32(n_in) / np.float32(n_out)
    idx = np.floor(np.arange(n_out, dtype=np.float32) * scale).astype(np.intp)
    return np.minimum(idx, n_in - 1)


def _upsample(x: np.ndarray, size) -> np.ndarray:
    """(n, h, w, c) -> (n, H, W, c), nearest (torch's interpolate(mode="nearest"))."""
    rows = _nearest_index(x.shape[1], size[0])
    cols = _nearest_index(x.shape[2], size[1])
    return x[:, rows[:, None], cols[None, :]]


def _conv(x: np.ndarray, taps: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """A valid 3x3 convolution (torch's Conv2d, stride 1, no padding): (n, h, w, c_in) ->
    (n, h - 2, w - 2, c_out); ``taps`` (3, 3, c_in, c_out), ``bias`` (c_out,).

    Nine matrix products on the image flattened to rows of pixels: tap (dy, dx) reads the rows
    ``dy * w + dx`` further on, a contiguous block (no copy per tap). At the end of each image row
    the last two outputs wrap onto the next row; they are cut off at the end.
    """
    n, h, w, c_in = x.shape
    rows = n * h * w
    flat = np.zeros((rows + 2 * w + 2, c_in), np.float32)
    flat[:rows] = x.reshape(rows, c_in)
    out = flat[:rows] @ taps[0, 0]
    part = np.empty_like(out)
    for dy in range(3):
        for dx in range(3):
            if dy or dx:
                shift = dy * w + dx
                np.matmul(flat[shift : shift + rows], taps[dy, dx], out=part)
                out += part
    out += bias
    return out.reshape(n, h, w, -1)


class NumpyNet:
    """BodyImageNet's forward pass in numpy: motor states (N, n_motor) in [-1, 1] -> (ŝ, ê), each
    (N, h, w, 3) float32 >= 0 (ŝ not clipped; :func:`predict` clips it).

    ``config``: the ModelConfig; ``weights``: {name: array} as in the torch model's ``state_dict``
    (:func:`read_model_file`), kept read-only as ``weights``. ``arm``: the joints of its motor input.
    """

    def __init__(self, config: ModelConfig, weights: dict):
        self.config = config
        own = weight_shapes(config)
        missing = [k for k in own if k not in weights or tuple(np.shape(weights[k])) != own[k]]
        if missing:
            raise ModelFileError(f"weights do not fit the network of {config}; first mismatch: {missing[0]}")
        self.weights = {}
        for k in own:
            a = np.array(weights[k], dtype=np.float32)
            a.setflags(write=False)
            self.weights[k] = a
        joints = getattr(config, "joints", None)
        self.arm: ArmConfig = ARM if joints is None else arm_for(joints)
        self.seed_shape = seed_shape(config)
        self.sizes = branch_sizes(config)
        # What the forward pass multiplies by, laid out once: dense layers transposed, each
        # convolution as (3, 3, c_in, c_out) so that one tap is a contiguous (c_in, c_out) matrix.
        w = self.weights
        self._dense = [(np.ascontiguousarray(w[f"trunk.{i}.weight"].T), w[f"trunk.{i}.bias"]) for i in (0, 2)]
        self._branches = {}
        for branch in ("image_branch", "error_branch"):
            layers = []
            for kind in ("deconv", "convs"):
                for i in range(3):
                    weight, bias = w[f"{branch}.{kind}.{i}.weight"], w[f"{branch}.{kind}.{i}.bias"]
                    layers.append((np.ascontiguousarray(weight.transpose(2, 3, 1, 0)), bias))
            self._branches[branch] = layers

    @property
    def n_parameters(self) -> int:
        return sum(a.size for a in self.weights.values())

    def _branch(self, z: np.ndarray, name: str) -> np.ndarray:
        layers = self._branches[name]
        x = z
        for size, (taps, bias) in zip(self.sizes, layers[:3]):
            x = _selu(_conv(_upsample(x, size), taps, bias))[:, :-2, :-2]
        for taps, bias in layers[3:5]:
            x = _selu(_conv(x, taps, bias))[:, :-2, :-2]
        taps, bias = layers[5]
        return np.ascontiguousarray(np.maximum(_conv(x, taps, bias), 0)[:, :-2, :-2])

    def __call__(self, unit) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(unit, np.float32).reshape(-1, self.config.n_motor)
        for weight_t, bias in self._dense:
            x = _selu(x @ weight_t + bias)
        z = x.reshape(-1, *self.seed_shape).transpose(0, 2, 3, 1)  # (N, 3, 12, 16) -> channels last
        return self._branch(z, "image_branch"), self._branch(z, "error_branch")


def load(path) -> tuple[NumpyNet, dict]:
    """(the NumpyNet of a ``model.pt``, its ``extra`` record); ModelFileError as :func:`read_model_file`."""
    config, weights, extra = read_model_file(path)
    return NumpyNet(config, weights), extra


def as_numpy_net(model) -> NumpyNet:
    """``model`` itself if it is a NumpyNet, else the NumpyNet of a torch BodyImageNet (its weights
    copied now: a later change to the torch model is not seen)."""
    if isinstance(model, NumpyNet):
        return model
    weights = {k: v.detach().cpu().float().numpy() for k, v in model.state_dict().items()}
    return NumpyNet(model.config, weights)


def predict(
    net: NumpyNet, motor_rad, batch_size: int = 4, clip: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted image and error for motor states (N, n_joints) radians in the net's joints (checked
    against their ranges), as :func:`bodyimage_lite.inference.predict`: ``s_hat``, ``e_hat`` (N, h, w, 3)
    float32, e_hat >= 0, s_hat clipped to [0, 1] unless ``clip=False``.

    ``batch_size`` postures at a time: a few keep the working memory small (about 4 MiB a posture
    for 60x80), which a server of many kernels cares about more than the last percent of speed.
    """
    unit = net.arm.normalise(net.arm.check_motor(motor_rad))
    h, w = net.config.height, net.config.width
    s_hat = np.empty((len(unit), h, w, 3), np.float32)
    e_hat = np.empty_like(s_hat)
    for i in range(0, len(unit), batch_size):
        s, e = net(unit[i : i + batch_size])
        s_hat[i : i + len(s)] = np.clip(s, 0, 1) if clip else s
        e_hat[i : i + len(e)] = e
    return s_hat, e_hat
