"""The paper's network: a dense trunk from the motor state, then two deconvolutional branches.

One branch predicts the image s_hat, the other the absolute prediction error e_hat; both are
(N, 3, h, w) and non-negative (final ReLU). Sizes follow the authors' code (docs/network.md):
for 60x80 and 32 filters there are 162,918 trainable parameters. No file I/O here: models are
saved and loaded by ``bodyimage_lite.runs``.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from bodyimage_lite.config import ModelConfig


class Branch(nn.Module):
    """Upsample -> conv (x3, "deconvolution"), then three convolutions down to 3 channels.

    All convolutions are 3x3, stride 1, valid padding; the "+2"/"+8" in the upsampling sizes
    compensate the pixels that valid padding eats, so the output is exactly (3, h, w).
    """

    def __init__(self, height: int, width: int, filters: int):
        super().__init__()
        f = filters
        self.sizes = [
            (height // 4 + 2, width // 4 + 2),
            (height // 2 + 2, width // 2 + 2),
            (height + 8, width + 8),
        ]
        self.deconv = nn.ModuleList([nn.Conv2d(3, f, 3), nn.Conv2d(f, f, 3), nn.Conv2d(f, f, 3)])
        self.convs = nn.ModuleList(
            [nn.Conv2d(f, f // 2, 3), nn.Conv2d(f // 2, f // 4, 3), nn.Conv2d(f // 4, 3, 3)]
        )
        self.act = nn.SELU(inplace=True)  # in place: no extra buffer, backward uses the output

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for size, conv in zip(self.sizes, self.deconv):
            x = self.act(conv(nn.functional.interpolate(x, size=size, mode="nearest")))
        x = self.act(self.convs[0](x))
        x = self.act(self.convs[1](x))
        return torch.relu(self.convs[2](x))


class BodyImageNet(nn.Module):
    """Motor state (N, n_joints) in [-1, 1] -> (s_hat, e_hat), each (N, 3, h, w) float, >= 0."""

    def __init__(self, config: ModelConfig = ModelConfig()):
        super().__init__()
        self.config = config
        h, w = config.height, config.width
        self.seed_shape = (3, round(h / 5), round(w / 5))  # 3 x 12 x 16 for 60x80
        self.trunk = nn.Sequential(
            nn.Linear(config.n_motor, 192),
            nn.SELU(),
            nn.Linear(192, math.prod(self.seed_shape)),
            nn.SELU(),
        )
        self.image_branch = Branch(h, w, config.filters)
        self.error_branch = Branch(h, w, config.filters)
        if config.init == "glorot":
            glorot_init(self)
        elif config.init != "pytorch":
            raise ValueError(f"model init must be 'pytorch' or 'glorot'; got {config.init!r}")

    def forward(self, motor_unit: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = self.trunk(motor_unit).view(-1, *self.seed_shape)
        if motor_unit.is_cpu and self.image_branch.deconv[0].weight.is_contiguous(
            memory_format=torch.channels_last
        ):
            z = z.contiguous(memory_format=torch.channels_last)
        return self.image_branch(z), self.error_branch(z)


def glorot_init(model: nn.Module) -> None:
    """The authors' initialisation (TF1 ``tf.layers`` defaults): Glorot-uniform weights, zero biases."""
    for module in model.modules():
        if isinstance(module, (nn.Linear, nn.Conv2d)):
            nn.init.xavier_uniform_(module.weight)
            nn.init.zeros_(module.bias)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def layer_table(model: BodyImageNet | None = None, config: ModelConfig = ModelConfig()) -> list[dict]:
    """Every layer of the network with its input and output shapes, for one motor state.

    Forward hooks on the trunk's layers and on each branch's convolutions; the nearest-neighbour
    upsampling before each "deconvolution" shows as the input shape of its convolution.
    Returns rows {"layer", "type", "input", "output", "params", "activation", "note"}
    (shapes without the batch axis).
    """
    if model is None:
        torch.manual_seed(0)
        model = BodyImageNet(config)
    rows, hooks = [], []

    def hook(name):
        def fn(module, inputs, output):
            rows.append(
                {
                    "layer": name,
                    "type": type(module).__name__,
                    "input": tuple(inputs[0].shape[1:]),
                    "output": tuple(output.shape[1:]),
                    "params": sum(p.numel() for p in module.parameters(recurse=False)),
                }
            )

        return fn

    for name, module in model.named_modules():
        if isinstance(module, (nn.Linear, nn.Conv2d)):
            hooks.append(module.register_forward_hook(hook(name)))
    try:
        with torch.no_grad():
            model.eval()
            model(torch.zeros(1, model.config.n_motor))
    finally:
        for h in hooks:
            h.remove()
    for row in rows:
        row["note"] = ""
        if row["layer"].startswith("trunk"):
            row["activation"] = "SELU"
            if row["layer"] == "trunk.2":
                row["note"] = f"reshaped to {tuple(model.seed_shape)}"
        else:
            row["activation"] = "ReLU" if row["layer"].endswith("convs.2") else "SELU"
            if ".deconv." in row["layer"]:
                row["note"] = f"after nearest upsampling to {row['input'][1:]}"
    return rows


def format_layer_table(rows: list[dict]) -> str:
    """A fixed-width text table of :func:`layer_table` rows, with the parameter total."""

    def shape(s):
        return "x".join(str(v) for v in s)

    lines = [f"{'layer':28s} {'input':>14s} {'output':>14s} {'act':>5s} {'params':>7s}  note"]
    for r in rows:
        lines.append(
            f"{r['layer']:28s} {shape(r['input']):>14s} {shape(r['output']):>14s} {r['activation']:>5s} "
            f"{r['params']:>7d}  {r['note']}"
        )
    lines.append(f"{'total':28s} {'':>14s} {'':>14s} {'':>5s} {sum(r['params'] for r in rows):>7d}")
    return "\n".join(lines)
