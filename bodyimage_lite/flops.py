"""The arithmetic one training step of the network costs, counted, not guessed: torch's
FlopCounterMode over a forward and a backward pass, and the forward pass by hand from the layer
table (the two must agree). Beside a machine's peak rate (:mod:`bodyimage_lite.hardware`) it gives
the share of the peak a step reaches (docs/speed.md).
"""

from __future__ import annotations

import torch
from torch.utils.flop_counter import FlopCounterMode

from bodyimage_lite.model import layer_table


def forward_flops_by_hand(model) -> int:
    """FLOPs of one motor state's forward pass from the layer table: 2 x multiply-adds of every
    convolution (3x3 kernels) and linear layer; activations and upsampling not counted."""
    total = 0
    for row in layer_table(model):
        if row["type"] == "Linear":
            total += 2 * row["input"][0] * row["output"][0]
        else:
            c_in, (c_out, h, w) = row["input"][0], row["output"]
            total += 2 * c_in * 9 * c_out * h * w
    return total


def training_step_flops(model, batch: int, losses) -> dict:
    """FLOPs of one training step at ``batch``, counted by torch's FlopCounterMode over the forward
    pass and the backward pass of ``losses`` (``losses.paper_losses``: (s_hat, e_hat, x) ->
    (L_rec, L_err)): {"forward", "backward", "total"}."""
    m = torch.rand(batch, model.config.n_motor) * 2 - 1
    x = torch.rand(batch, 3, model.config.height, model.config.width)
    with FlopCounterMode(display=False) as fwd:
        l_rec, l_err = losses(*model(m), x)
        loss = l_rec + 0.5 * l_err
    with FlopCounterMode(display=False) as bwd:
        loss.backward()
    model.zero_grad(set_to_none=True)
    f, b = fwd.get_total_flops(), bwd.get_total_flops()
    return {"forward": int(f), "backward": int(b), "total": int(f + b)}
