"""The paper's network: a dense trunk from the motor state, then two deconvolutional branches.

One branch predicts the image s_hat, the other the absolute prediction error e_hat; both are
(N, 3, h, w) and non-negative (final ReLU). Sizes follow the authors' code (SPEC): for 60x80
and 32 filters there are 162,918 trainable parameters.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import torch
from torch import nn

from .config import ModelConfig

MODEL_FORMAT = "bodyimage_lite.model/1"


class Branch(nn.Module):
    """Upsample -> conv (x3, "deconvolution"), then three convolutions down to 3 channels.

    All convolutions are 3x3, stride 1, valid padding; the "+2"/"+8" in the upsampling sizes
    compensate the pixels that valid padding eats, so the output is exactly (3, h, w).
    """

    def __init__(self, height: int, width: int, filters: int):
        super().__init__()
        f = filters
        self.sizes = [(height // 4 + 2, width // 4 + 2), (height // 2 + 2, width // 2 + 2), (height + 8, width + 8)]
        self.deconv = nn.ModuleList([nn.Conv2d(3, f, 3), nn.Conv2d(f, f, 3), nn.Conv2d(f, f, 3)])
        self.convs = nn.ModuleList([nn.Conv2d(f, f // 2, 3), nn.Conv2d(f // 2, f // 4, 3), nn.Conv2d(f // 4, 3, 3)])
        self.act = nn.SELU(inplace=True)  # in place: no extra buffer, backward uses the output

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for size, conv in zip(self.sizes, self.deconv):
            x = self.act(conv(nn.functional.interpolate(x, size=size, mode="nearest")))
        x = self.act(self.convs[0](x))
        x = self.act(self.convs[1](x))
        return torch.relu(self.convs[2](x))


class BodyImageNet(nn.Module):
    """Motor state (N, 4) in [-1, 1] -> (s_hat, e_hat), each (N, 3, h, w) float, >= 0."""

    def __init__(self, config: ModelConfig = ModelConfig()):
        super().__init__()
        self.config = config
        h, w = config.height, config.width
        self.seed_shape = (3, round(h / 5), round(w / 5))  # 3 x 12 x 16 for 60x80
        self.trunk = nn.Sequential(
            nn.Linear(config.n_motor, 192), nn.SELU(),
            nn.Linear(192, math.prod(self.seed_shape)), nn.SELU(),
        )
        self.image_branch = Branch(h, w, config.filters)
        self.error_branch = Branch(h, w, config.filters)

    def forward(self, motor_unit: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = self.trunk(motor_unit).view(-1, *self.seed_shape)
        if motor_unit.is_cpu and self.image_branch.deconv[0].weight.is_contiguous(memory_format=torch.channels_last):
            z = z.contiguous(memory_format=torch.channels_last)
        return self.image_branch(z), self.error_branch(z)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


class ModelFileError(ValueError):
    """A model file is missing, foreign, or made for another architecture or resolution."""


def save_model(model: BodyImageNet, path, extra: dict | None = None) -> Path:
    """Write weights (plain tensors) and the model config atomically; loadable with weights_only=True."""
    import os

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": MODEL_FORMAT,
        "model_config": dataclasses.asdict(model.config),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
        "extra": extra or {},
    }
    tmp = path.with_name(path.name + ".partial")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_model(path, expect: ModelConfig | None = None, device="cpu") -> tuple[BodyImageNet, dict]:
    """Load a model saved by :func:`save_model`; returns (model in eval mode, extra dict).

    ``expect``: raise ModelFileError unless the file's architecture matches (e.g. a data set's size).
    """
    path = Path(path)
    if not path.exists():
        raise ModelFileError(f"model file {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # pickle errors, truncation, a file that is not torch's
        raise ModelFileError(f"{path} is not a bodyimage_lite model file (or is truncated): {e}") from None
    if not isinstance(payload, dict) or payload.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{path} is not a bodyimage_lite model file (format {MODEL_FORMAT!r} expected)")
    try:
        config = ModelConfig(**payload["model_config"])
    except TypeError as e:
        raise ModelFileError(f"{path}: unknown model settings: {e}") from None
    if expect is not None and (expect.height, expect.width) != (config.height, config.width):
        raise ModelFileError(
            f"{path} predicts {config.height}x{config.width} images but the data are "
            f"{expect.height}x{expect.width}; train a model at that size or generate data with --size "
            f"{config.height}x{config.width}"
        )
    model = BodyImageNet(config)
    own = model.state_dict()
    theirs = payload["state_dict"]
    bad = [k for k in own if k not in theirs or tuple(theirs[k].shape) != tuple(own[k].shape)]
    if bad or set(theirs) - set(own):
        raise ModelFileError(
            f"{path}: its weights do not fit the network described by its own config "
            f"({config}); first mismatch: {(bad or sorted(set(theirs) - set(own)))[0]}"
        )
    model.load_state_dict(theirs)
    return model.to(device).eval(), payload.get("extra", {})
