"""Why the error branch dies at a high LR: its layers watched along a real run.

A run of the paper's network at batch 32 (profile ``quick32``) at LR >= 3e-3 loses its error branch
(docs/experiments.md, "Time to quality"): ê becomes 0 for every pixel, so the branch's final ReLU passes
no gradient and the run cannot recover (training.DeadErrorBranchError). To see which layer goes first and at which step, the run is trained as
usual (the kit's one training loop) but stopped every ``every`` iterations (``until=``, which writes a
checkpoint; a resumed run is the same run to the bit); at each stop the checkpoint's network is probed on
a fixed batch of training motor states:

- ``positive``: the share of the final convolution's outputs above 0 (what the ReLU lets through; 0 is
  death), and the final convolution's bias (one value a colour channel);
- ``spread``: how much ê changes with the posture (the standard deviation across the probed postures,
  averaged over pixels and colours). A branch whose ê is the same for every posture is dead too, even
  with outputs above 0: it cannot tell the body from the world, and it gets no useful gradient (its
  layers saturated);
- for every convolution of the error branch, the mean and standard deviation of its output (before the
  ReLU for the last one), to see where the activations drift;
- from Adam's state, each error-branch layer's mean update size |LR m / (sqrt(v) + eps)|, to see which
  layer moved most just before.

``bodyimage error-branch`` runs it and writes ``error_branch.json`` and ``error_branch.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from bodyimage_lite.figures import error_branch_figure, save_figure
from bodyimage_lite.runs import load_checkpoint, read_json, write_json
from bodyimage_lite.schedules import lr_at
from bodyimage_lite.subsets import random_subset
from bodyimage_lite.training import DEAD_SPREAD, DeadErrorBranchError, error_spread, train_or_resume

# The branch counts as dead from the first probe where fewer than this share of its final outputs are
# above 0: what the ReLU lets through, and so the share of components that still get a gradient.
DEAD_SHARE = 1e-3
# ... or where ê hardly changes with the posture: below training.DEAD_SPREAD (the training loop's rule).
DEAD_RULE = f"at most {100 * DEAD_SHARE:g} % of its outputs above 0, or ê the same for every posture"


def dead_from(record: dict) -> int | None:
    """The first probed iteration at which the branch is dead (:data:`DEAD_SHARE`, :data:`DEAD_SPREAD`;
    records without ``spread`` are judged by the share alone), or None."""
    spreads = record.get("spread") or [np.inf] * len(record["iteration"])
    return next(
        (
            i
            for i, p, s in zip(record["iteration"], record["positive"], spreads)
            if p < DEAD_SHARE or s < DEAD_SPREAD
        ),
        None,
    )


def error_branch_layers(model) -> list[tuple[str, torch.nn.Module]]:
    """The error branch's convolutions, in order: (name, module)."""
    return [(n, m) for n, m in model.error_branch.named_modules() if isinstance(m, torch.nn.Conv2d)]


@torch.no_grad()
def probe(model, motor_unit: torch.Tensor) -> dict:
    """The error branch on ``motor_unit`` ((N, n_joints) in [-1, 1], N >= 2): {"positive": share of the final
    convolution's outputs > 0, "spread": ê's standard deviation across the N postures, averaged over its
    (3, h, w) components, "bias": its bias (3,), "layers": {name: [mean, std] of each conv's output}}."""
    outputs, hooks = {}, []
    for name, module in error_branch_layers(model):
        hooks.append(module.register_forward_hook(lambda m, i, o, name=name: outputs.__setitem__(name, o)))
    try:
        model.eval()
        model(motor_unit)
    finally:
        for h in hooks:
            h.remove()
    last_name, last = error_branch_layers(model)[-1]
    final = outputs[last_name].float()
    return {
        "positive": float((final > 0).float().mean()),
        "spread": error_spread(torch.relu(final)),
        "bias": last.bias.float().tolist(),
        "layers": {n: [float(o.float().mean()), float(o.float().std())] for n, o in outputs.items()},
    }


def update_sizes(state: dict, model, lr: float) -> dict:
    """Each error-branch layer's mean Adam update size, |lr m_hat / (sqrt(v_hat) + eps)| with ``lr`` times
    its parameter group's ``lr_scale``, from a checkpoint's optimiser ``state`` (parameters in
    ``model.parameters()`` order)."""
    index = {id(p): i for i, p in enumerate(model.parameters())}
    opt_state = state["optimizer"]["state"]
    # a parameter group's lr_scale (error_lr_scale: the error branch's own LR) applies to its parameters
    scale = {i: g.get("lr_scale", 1.0) for g in state["optimizer"]["param_groups"] for i in g["params"]}
    eps = state["optimizer"]["param_groups"][0].get("eps", 1e-8)
    betas = state["optimizer"]["param_groups"][0].get("betas", (0.9, 0.999))
    sizes = {}
    for name, module in error_branch_layers(model):
        s = opt_state.get(index[id(module.weight)])
        if not s:
            continue
        step = float(s["step"])
        m_hat = s["exp_avg"] / (1 - betas[0] ** step)
        v_hat = s["exp_avg_sq"] / (1 - betas[1] ** step)
        step_lr = lr * scale.get(index[id(module.weight)], 1.0)
        sizes[name] = float((step_lr * m_hat / (v_hat.sqrt() + eps)).abs().mean())
    return sizes


def watch_error_branch(data, out, cfg, until: int, every: int = 50, n_probe: int = 64) -> dict:
    """Train ``cfg`` on ``data`` into run folder ``out`` up to iteration ``until``, probing the error
    branch every ``every`` iterations (:func:`probe`, :func:`update_sizes`). Continues where a previous
    call stopped. Returns and writes ``out/error_branch.json``: {"iteration", "positive", "spread", "bias",
    "layers", "updates"} lists, "dead_from" (:func:`dead_from`) and "died": None or the loop's message
    (it stops a run dead for 300 iterations); plus ``error_branch.png``."""
    out = Path(out)
    record = read_json(out / "error_branch.json") or {
        "iteration": [],
        "positive": [],
        "spread": [],
        "bias": [],
        "layers": [],
        "updates": [],
        "died": None,
    }
    rng = np.random.default_rng(0)
    motor = torch.from_numpy(data.arm.normalise(data.motor[random_subset(len(data), n_probe, rng)]))
    done = record["iteration"][-1] if record["iteration"] else 0
    for stop in range(done + every, min(until, cfg.iterations) + 1, every):
        try:
            train_or_resume(data, out, cfg, fit_threshold=False, progress=False, until=stop)
        except DeadErrorBranchError as e:
            record["died"] = str(e)
            break
        ck = load_checkpoint(out)
        model = ck.model()
        p = probe(model, motor)
        record["iteration"].append(ck.iteration)
        record["positive"].append(p["positive"])
        record["spread"].append(p["spread"])
        record["bias"].append(p["bias"])
        record["layers"].append(p["layers"])
        record["updates"].append(update_sizes(ck.state, model, lr_at(cfg, ck.iteration - 1)))
        write_json(out / "error_branch.json", record)
    record["dead_from"] = dead_from(record)
    write_json(out / "error_branch.json", record)
    save_figure(error_branch_figure(record), out / "error_branch.png")
    return record
