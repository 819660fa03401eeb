"""The checks of lesson 03: losses and schedules (Eq. 2-3)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from bodyimage_lite.checks.feedback import (
    Case,
    Hint,
    Result,
    Results,
    Unreadable,
    _correct,
    _Exercise,
    _fmt,
    _kind,
)
from bodyimage_lite.config import TrainConfig
from bodyimage_lite.schedules import alpha_at, lr_at

_SUM_HINT = Hint(
    "average the errors over all elements, do not sum them: Eq. 2 and 3 are means.",
    "the reduction: the tensor's mean, not its sum.",
)
_SQUARED = Hint("use absolute errors, not squared ones.", "the power of the error: none, an absolute value.")


@dataclass(frozen=True)
class _Odd:
    """Losses that are not two scalar tensors with gradients: ``text`` says what they are instead."""

    text: str


def _with_gradients(fn):
    """``fn`` as the check sees it: on fresh leaf copies of s_hat and e_hat, the pair it returns read
    as (L_rec, L_err, gradient of their sum with respect to s_hat, with respect to e_hat), float64
    numpy, or an :class:`_Odd` saying why it cannot be read so."""

    def run(s_hat, e_hat, s):
        sh, eh = s_hat.clone().requires_grad_(True), e_hat.clone().requires_grad_(True)
        out = fn(sh, eh, s)
        if not isinstance(out, (tuple, list)) or len(out) != 2:
            return _Odd(f"it returned {_kind(out)}, but it should return the pair (L_rec, L_err)")
        for name, t in zip(("L_rec", "L_err"), out, strict=True):
            if not isinstance(t, torch.Tensor):
                return _Odd(
                    f"{name} should be a scalar torch tensor, but it is {_kind(t)}: a number from .item() "
                    "or numpy carries no gradient"
                )
            if t.numel() != 1:
                return _Odd(f"{name} should be one number, a mean, but it has shape {tuple(t.shape)}")
            if not t.requires_grad:
                return _Odd(
                    f"{name} carries no gradient: compute it with torch operations on s_hat and e_hat, "
                    "without .detach(), .item() or numpy"
                )
        grads = torch.autograd.grad((out[0] + out[1]).sum(), (sh, eh), allow_unused=True)
        g_s, g_e = (torch.zeros(tuple(s.shape)) if g is None else g.detach() for g in grads)
        # tensors as they are: the check reads their precision (float32, float16, bfloat16)
        return (out[0].detach().reshape(()), out[1].detach().reshape(()), g_s, g_e)

    return run


class _Losses(Results):
    """The spec of 3.1's result: L_rec, L_err and the two gradients, each a :class:`Result`."""

    parts = (
        Result("L_rec", rtol=1e-6, atol=1e-9),
        Result("L_err", rtol=1e-6, atol=1e-9),
        Result("the gradient of L_rec + L_err with respect to s_hat", rtol=1e-6, atol=1e-9),
        Result("the gradient of L_rec + L_err with respect to e_hat", rtol=1e-6, atol=1e-9),
    )

    def _split(self, got):
        if isinstance(got, _Odd):
            raise Unreadable(got.text)
        return got


def _reference(s_hat, e_hat, s):
    """The paper's losses in float64 (whatever the inputs' precision), read as the check reads them."""
    err = lambda sh, eh, s: (sh - s).abs()  # noqa: E731
    return _with_gradients(lambda sh, eh, t: (err(sh, eh, t).mean(), (eh - err(sh, eh, t)).abs().mean()))(
        s_hat.double(), e_hat.double(), s.double()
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
        Case(
            "one pixel (s_hat = (0.5, 0.2, 0.9), e_hat = (0.5, 0.2, 0.1), s = (0.1, 0.3, 0.6))", tuple(pixel)
        ),
        Case(
            "random tensors of shape (2, 3, 4, 5)",
            (
                torch.rand(2, 3, 4, 5, generator=g),
                0.5 * torch.rand(2, 3, 4, 5, generator=g),
                torch.rand(2, 3, 4, 5, generator=g),
            ),
        ),
    ]
    mistakes = [
        (lambda sh, eh, s: (((sh - s) ** 2).mean(), (eh - (sh - s).abs()).abs().mean()), _SQUARED),
        (lambda sh, eh, s: ((sh - s).abs().mean(), ((eh - (sh - s).abs()) ** 2).mean()), _SQUARED),
        (lambda sh, eh, s: (((sh - s) ** 2).mean(), ((eh - (sh - s) ** 2) ** 2).mean()), _SQUARED),
        (lambda sh, eh, s: (((sh - s) ** 2).mean(), (eh - (sh - s) ** 2).abs().mean()), _SQUARED),
        (
            lambda sh, eh, s: ((sh - s).abs().mean(), (eh - (sh - s) ** 2).abs().mean()),
            Hint(
                "the target of ê is the absolute error, not the squared one.",
                "the target inside L_err: the absolute value of the difference.",
            ),
        ),
        (
            lambda sh, eh, s: ((sh - s).abs().mean(), (eh - s).abs().mean()),
            Hint(
                "L_err must compare ê with the absolute error of ŝ, not with s.",
                "the target inside L_err.",
            ),
        ),
        (
            lambda sh, eh, s: ((sh - s).abs().mean(), (eh - (sh - s)).abs().mean()),
            Hint(
                "the target of ê is the absolute error, not the signed difference.",
                "the target inside L_err: take its absolute value.",
            ),
        ),
        (
            lambda sh, eh, s: ((sh - s).abs().mean(), (eh - (sh - s).abs().detach()).abs().mean()),
            Hint(
                "the paper's L_err is not detached: its gradient also reaches ŝ.",
                "the target inside L_err: leave it attached to the graph.",
            ),
        ),
        (lambda sh, eh, s: ((sh - s).abs().sum(), (eh - (sh - s).abs()).abs().sum()), _SUM_HINT),
        (lambda sh, eh, s: ((sh - s).abs().sum(), (eh - (sh - s).abs()).abs().mean()), _SUM_HINT),
        (lambda sh, eh, s: ((sh - s).abs().mean(), (eh - (sh - s).abs()).abs().sum()), _SUM_HINT),
        (
            lambda sh, eh, s: (sh - s).abs().mean() + (eh - (sh - s).abs()).abs().mean(),
            Hint(
                "return the pair of losses, not their sum: the training weighs L_err by alpha.",
                "the return statement: two values.",
            ),
        ),
    ]
    ex.check(student, cases, _reference, _Losses(), mistakes, adapt=_with_gradients)
    _correct("paper_losses gives the paper's L_rec and L_err, and the gradient of L_err also reaches s_hat.")


def _points(names, points) -> list[Case]:
    return [Case(", ".join(f"{n}={_fmt(v)}" for n, v in zip(names, p, strict=True)), p) for p in points]


def schedules(lr_schedule, alpha_schedule) -> None:
    """Check exercise 3.2: ``lr_schedule(it, iterations, lr_start, lr_end)`` and
    ``alpha_schedule(it, iterations, fraction)``.

    The LR falls linearly from lr_start at it = 0 to lr_end at it = iterations - 1; alpha rises linearly
    from 0 at it = 0 to 1 at it = fraction * iterations, then stays 1. Exact to 1e-12 (relative) in float64.
    References: ``schedules.lr_at`` and ``schedules.alpha_at``.
    """
    lr = _Exercise("3.2", "lr_schedule")
    points = [(0, 11, 1.0, 0.0), (5, 11, 1.0, 0.0), (10, 11, 1.0, 0.0)] + [
        (it, 50, 2e-3, 1e-5) for it in range(50)
    ]
    lr.check(
        lr_schedule,
        _points(("it", "iterations", "lr_start", "lr_end"), points),
        lambda it, n, a, b: lr_at(TrainConfig(n, lr_start=a, lr_end=b), it),
        Result("the LR", rtol=1e-12, atol=1e-15, cond=1e3),
        [
            (
                lambda it, n, a, b: a + (b - a) * it / n,
                Hint(
                    "the LR must reach its end value at the last iteration, which is one before the number "
                    "of iterations: the ramp's length is one step shorter.",
                    "the divisor of the ramp.",
                ),
            ),
            (
                lambda it, n, a, b: b + (a - b) * it / (n - 1),
                Hint(
                    "the LR starts at its start value and ends at its end value, not the other way.",
                    "swap the start and the end.",
                ),
            ),
        ],
    )

    alpha = _Exercise("3.2", "alpha_schedule")
    points = [(0, 100, 0.5), (25, 100, 0.5), (50, 100, 0.5), (80, 100, 0.5)] + [
        (it, 40, 0.3) for it in range(40)
    ]
    alpha.check(
        alpha_schedule,
        _points(("it", "iterations", "fraction"), points),
        lambda it, n, f: alpha_at(TrainConfig(n, alpha_fraction=f), it),
        Result("alpha", rtol=1e-12, atol=1e-15, cond=10),
        [
            (
                lambda it, n, f: it / (f * n),
                Hint(
                    "alpha must stay at 1 once the ramp gets there.",
                    "cap the ramp's value at 1.",
                ),
            ),
            (
                lambda it, n, f: min(1.0, it / (f * (n - 1))),
                Hint(
                    "alpha reaches 1 at the fraction of the number of iterations, not of one less.",
                    "the ramp's length.",
                ),
            ),
            (
                lambda it, n, f: min(1.0, it * f / n),
                Hint(
                    "the ramp's length is the fraction times the iterations: divide by it.",
                    "where the fraction goes: in the divisor.",
                ),
            ),
        ],
    )
    _correct(
        "lr_schedule falls linearly from lr_start to lr_end at the last iteration, and alpha_schedule rises "
        "linearly to 1 and stays there."
    )
