"""The checks of lesson 03: losses and schedules (Eq. 2-3)."""

from __future__ import annotations

import numpy as np
import torch

from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
    _fmt,
    _kind,
)
from bodyimage_lite.config import TrainConfig
from bodyimage_lite.schedules import alpha_at, lr_at

_SUM_HINT = Hint(
    "average the errors over all elements, do not sum them (Eq. 2 and 3 are means).",
    "reduce with the tensor's mean, not its sum.",
)


def _reference_losses(s_hat, e_hat, s, detach: bool = False):
    """L_rec, L_err and the gradients of their sum with respect to s_hat and e_hat (as numpy)."""
    sh, eh = s_hat.clone().requires_grad_(True), e_hat.clone().requires_grad_(True)
    err = (sh - s).abs()
    l_rec, l_err = err.mean(), (eh - (err.detach() if detach else err)).abs().mean()
    g_s, g_e = torch.autograd.grad(l_rec + l_err, (sh, eh))
    return l_rec.item(), l_err.item(), g_s.numpy(), g_e.numpy()


def _check_losses(ex: _Exercise, student, case: str, s_hat, e_hat, s) -> None:
    sh, eh = s_hat.clone().requires_grad_(True), e_hat.clone().requires_grad_(True)
    out = ex.call(student, (sh, eh, s.clone()), case, copy_args=False)
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        ex.fail(f"on {case} it returned {_kind(out)}; return the pair (L_rec, L_err).")
    for name, t in zip(("L_rec", "L_err"), out, strict=True):
        if not isinstance(t, torch.Tensor):
            ex.fail(
                f"on {case}, {name} is {_kind(t)}, not a torch tensor. Hint: stay with torch "
                "operations (a number from .item() or numpy carries no gradient)."
            )
        if t.numel() != 1:
            ex.fail(
                f"on {case}, {name} should be one number, but it has shape {tuple(t.shape)}. "
                "Hint: average over all elements (Eq. 2 and 3 are means over every pixel component)."
            )
        if not t.requires_grad:
            ex.fail(
                f"on {case}, {name} carries no gradient. Hint: compute it with torch operations on s_hat and "
                "e_hat, without .detach(), .item() or numpy."
            )
    l_rec, l_err, g_s, g_e = _reference_losses(s_hat, e_hat, s)
    diff = s_hat - s
    err = diff.abs()
    squared = "use absolute errors, not squared ones."
    tol = {"rtol": 1e-5, "atol": 1e-7}
    rec_mistakes = [
        (float((diff**2).mean()), squared),
        (float(err.sum()), _SUM_HINT),
    ]
    ex.compare(out[0].detach().item(), l_rec, case, "L_rec", mistakes=rec_mistakes, **tol)
    ex.compare(
        out[1].detach().item(),
        l_err,
        case,
        "L_err",
        **tol,
        mistakes=[
            (float((e_hat - s).abs().mean()), "L_err must compare e_hat with |s_hat - s|, not with s."),
            (float(((e_hat - err) ** 2).mean()), squared),
            (
                float((e_hat - diff**2).abs().mean()),
                "the target of e_hat is the absolute error |s_hat - s|, not squared.",
            ),
            (
                float((e_hat - diff).abs().mean()),
                "the target of e_hat is the absolute error |s_hat - s|, not s_hat - s.",
            ),
            (float((e_hat - err).abs().sum()), _SUM_HINT),
        ],
    )
    grads = torch.autograd.grad((out[0] + out[1]).sum(), (sh, eh), allow_unused=True)
    g_s_got, g_e_got = (np.zeros(s.shape) if g is None else g.numpy() for g in grads)
    _, _, g_s_detached, _ = _reference_losses(s_hat, e_hat, s, detach=True)
    ex.compare(
        g_s_got,
        g_s,
        case,
        "the gradient of L_rec + L_err with respect to s_hat",
        rtol=1e-4,
        atol=1e-7,
        mistakes=[(g_s_detached, "the paper's L_err is not detached: its gradient also reaches s_hat.")],
    )
    ex.compare(
        g_e_got, g_e, case, "the gradient of L_rec + L_err with respect to e_hat", rtol=1e-4, atol=1e-7
    )


def paper_losses(student) -> None:
    """Check exercise 3.1: ``paper_losses(s_hat, e_hat, s)``.

    torch tensors (B, 3, h, w) -> (L_rec, L_err) scalar tensors: L_rec = mean |s_hat - s|,
    L_err = mean |e_hat - |s_hat - s||, the target not detached. Values and gradients are checked.
    """
    ex = _Exercise("3.1")
    g = torch.Generator().manual_seed(31)
    pixel = [torch.tensor(v).reshape(1, 3, 1, 1) for v in ([0.5, 0.2, 0.9], [0.5, 0.2, 0.1], [0.1, 0.3, 0.6])]
    cases = [
        ("one pixel (s_hat = (0.5, 0.2, 0.9), e_hat = (0.5, 0.2, 0.1), s = (0.1, 0.3, 0.6))", *pixel),
        (
            "random tensors of shape (2, 3, 4, 5)",
            torch.rand(2, 3, 4, 5, generator=g),
            0.5 * torch.rand(2, 3, 4, 5, generator=g),
            torch.rand(2, 3, 4, 5, generator=g),
        ),
    ]
    for case, s_hat, e_hat, s in cases:
        _check_losses(ex, student, case, s_hat, e_hat, s)
    _correct("paper_losses gives the paper's L_rec and L_err, and the gradient of L_err also reaches s_hat.")


def _check_points(ex: _Exercise, student, names, points, reference, what: str, mistakes) -> None:
    """Call ``student(*p)`` at each point and compare with ``reference(*p)``.

    ``mistakes(*p)``: (what a typical mistake returns, hint) pairs.

    ``names``: the arguments' names, for the messages.
    """
    for p in points:
        case = ", ".join(f"{n}={_fmt(v)}" for n, v in zip(names, p, strict=True))
        got = ex.call(student, p, case)
        ex.compare(got, reference(*p), case, what, mistakes=mistakes(*p), rtol=1e-12, atol=1e-15)


def schedules(lr_schedule, alpha_schedule) -> None:
    """Check exercise 3.2: ``lr_schedule(it, iterations, lr_start, lr_end)`` and
    ``alpha_schedule(it, iterations, fraction)``.

    The LR falls linearly from lr_start at it = 0 to lr_end at it = iterations - 1; alpha rises linearly
    from 0 at it = 0 to 1 at it = fraction * iterations, then stays 1. Exact to 1e-12 (relative).
    References: ``schedules.lr_at`` and ``schedules.alpha_at``.
    """
    lr = _Exercise("3.2", "lr_schedule")
    points = [(0, 11, 1.0, 0.0), (5, 11, 1.0, 0.0), (10, 11, 1.0, 0.0)] + [
        (it, 50, 2e-3, 1e-5) for it in range(50)
    ]

    def lr_mistakes(it, n, a, b):
        return [
            (
                a + (b - a) * it / n,
                "the LR must reach lr_end at the last iteration, it = iterations - 1: "
                "divide by iterations - 1, not iterations.",
            ),
            (b + (a - b) * it / (n - 1), "the LR starts at lr_start and falls to lr_end, not the other way."),
        ]

    _check_points(
        lr,
        lr_schedule,
        ("it", "iterations", "lr_start", "lr_end"),
        points,
        lambda it, n, a, b: lr_at(TrainConfig(n, lr_start=a, lr_end=b), it),
        "the LR",
        lr_mistakes,
    )

    alpha = _Exercise("3.2", "alpha_schedule")
    points = [(0, 100, 0.5), (25, 100, 0.5), (50, 100, 0.5), (80, 100, 0.5)] + [
        (it, 40, 0.3) for it in range(40)
    ]

    def alpha_mistakes(it, n, f):
        return [
            (
                it / (f * n),
                Hint(
                    "alpha must stay at 1 once the ramp gets there.",
                    "return the smaller of 1 and the ramp's value.",
                ),
            ),
            (
                min(1.0, it / (f * (n - 1))),
                "alpha reaches 1 at it = fraction * iterations, not fraction * (iterations - 1).",
            ),
            (min(1.0, it * f / n), "divide by the ramp's length, fraction * iterations."),
        ]

    _check_points(
        alpha,
        alpha_schedule,
        ("it", "iterations", "fraction"),
        points,
        lambda it, n, f: alpha_at(TrainConfig(n, alpha_fraction=f), it),
        "alpha",
        alpha_mistakes,
    )
    _correct(
        "lr_schedule falls linearly from lr_start to lr_end at the last iteration, and alpha_schedule rises "
        "linearly to 1 and stays there."
    )
