"""The paper's losses, Eq. 2-3 (docs/losses.md): L = L_rec + alpha * L_err."""

from __future__ import annotations


def paper_losses(s_hat, e_hat, s, detach_error_target: bool = False):
    """The paper's Eq. 2-3 for a batch (docs/losses.md): (L_rec, L_err), scalar tensors.

    s_hat, e_hat, s: (B, 3, h, w), s in [0, 1]. L_rec = mean |s_hat - s|;
    L_err = mean |e_hat - |s_hat - s||, whose target is not detached in the authors' code, so
    L_err's gradient also reaches the image branch.
    """
    err = (s_hat.float() - s).abs()
    target = err.detach() if detach_error_target else err
    return err.mean(), (e_hat.float() - target).abs().mean()
