"""Evaluate a trained model as the paper does: T from training motor states, metrics on a test set.

Writes ``metrics.json``, ``per_sample_metrics.npz`` and Figs. 4-7 into the run folder (or ``out``).
Nothing here looks at the test set to choose T (docs/metrics.md, docs/threshold.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage
from tqdm.auto import tqdm

from bodyimage_lite.analysis import object_in_mask
from bodyimage_lite.config import PAPER_RESULTS, PAPER_THRESHOLD, ModelConfig, ThresholdConfig
from bodyimage_lite.figures import (
    evaluation_figure,
    histogram_figure,
    results_figure,
    save_figure,
    sweep_figure,
)
from bodyimage_lite.inference import joint_sweeps, predict
from bodyimage_lite.masks import body_mask, object_pixels
from bodyimage_lite.metrics import PROTOCOLS, Scores, score_predictions, summarise
from bodyimage_lite.runs import (
    MODEL_FILE,
    latest_weights,
    recorded_path,
    save_npz,
    save_threshold,
    stored_threshold,
    write_json,
)
from bodyimage_lite.subsets import random_subset
from bodyimage_lite.threshold import threshold_for_model


def score_model(model, threshold: float, test_ds) -> Scores:
    """Predict every test sample's image and error, then :func:`bodyimage_lite.metrics.score_predictions` (no files)."""
    s_hat, e_hat = predict(model, test_ds.motor)
    return score_predictions(s_hat, e_hat, threshold, test_ds)


def evaluate(
    model_name,
    test_ds,
    train_ds,
    out=None,
    method: str = "auto",
    figures: bool = True,
    progress: bool = True,
    protocol: str = "kit",
    require_body_mode: bool = True,
) -> dict:
    """Compute T from ``train_ds`` (both GMMs), metrics on ``test_ds``, figures; write metrics.json.

    ``model_name``: ``"pretrained"``, a run folder or a model.pt. ``method`` picks which threshold
    the headline numbers use (``auto``, ``gmm``, ``gmm-log``); both are reported. ``protocol``
    picks the headline's ground truth (``kit`` or ``authors``, ``metrics.score_predictions``);
    both are reported, each also at the paper's fixed T (``config.PAPER_THRESHOLD``). ``require_body_mode=False``: a
    model whose errors show no body mode is still scored, at its mixture's crossing, and the
    record says so (``threshold_reason``). A model.pt with no T beside it (no ``threshold.json``, or
    one of no body mode) gets this T written there (``runs.save_threshold``), for the commands that
    need it. Returns the metrics dict.
    """
    h, w = test_ds.size
    # a finished run's model.pt, else (a run still training) its latest usable checkpoint, named in the record
    weights = latest_weights(model_name, expect=ModelConfig(height=h, width=w))
    mfile, model, extra = weights.path, weights.model, weights.extra
    if train_ds.size != test_ds.size:
        raise ValueError(f"the training data are {train_ds.size}, the test data {test_ds.size}: use one size")
    out = Path(out) if out else mfile.parent
    steps = tqdm(total=4, desc="evaluating", disable=not progress)
    try:
        tcfg = ThresholdConfig(require_body_mode=require_body_mode)
        choice, errors = threshold_for_model(model, train_ds.motor, tcfg, method)
    except Exception:
        steps.close()  # the error's message, not a stalled bar, is the last line the user sees
        raise
    steps.update(2)
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {', '.join(PROTOCOLS)}; got {protocol!r}")
    raw, e_hat = predict(model, test_ds.motor, clip=False)
    s_hat = np.clip(raw, 0, 1)
    by_method, scores = {}, {}
    for m, fit in choice.fits.items():
        if fit.threshold is None:
            continue
        scores[m] = score_predictions(s_hat, e_hat, fit.threshold, test_ds)
        by_method[m] = {
            "threshold": fit.as_dict(),
            "mask_match": summarise(scores[m].mask_match),
            "appearance_match": summarise(scores[m].appearance_match),
        }
    steps.update()
    head = scores[choice.method]
    authors = score_predictions(raw, e_hat, choice.threshold, test_ds, "authors")
    summaries = {"kit": head.summary(), "authors": authors.summary()}
    at_paper_t = {
        "kit": score_predictions(s_hat, e_hat, PAPER_THRESHOLD, test_ds).summary(),
        "authors": score_predictions(raw, e_hat, PAPER_THRESHOLD, test_ds, "authors").summary(),
    }
    if protocol == "authors":
        head = authors
    metrics = {
        "model": recorded_path(mfile),
        "test_set": str(test_ds.path),
        "train_set": str(train_ds.path),
        **summaries[protocol],
        "protocol": protocol,
        "protocols": summaries,
        "at_paper_threshold": at_paper_t,
        "threshold_method": choice.method,
        "threshold_reason": choice.reason,
        "by_method": by_method,
        "paper": PAPER_RESULTS,
        "training": extra,
    }
    if test_ds.extra_coverage:  # a scenario's objects: how much of each the body mask takes
        metrics["objects"] = _object_metrics(head, test_ds)
    if mfile.name == MODEL_FILE and stored_threshold(mfile, required=False)[0] is None:
        save_threshold(mfile, choice.as_dict())  # a model without its T gets this one, for every reader
    write_json(out / "metrics.json", metrics)
    save_npz(  # arm_share: the share of each test image the arm covers (the explorer's "worst" needs it)
        out / "per_sample_metrics.npz",
        mask_match=head.mask_match,
        appearance_match=head.appearance_match,
        arm_share=test_ds.true_mask().mean((1, 2)),
    )
    if figures:
        _evaluation_figures(model, train_ds, test_ds, errors, choice.fit, head, out / "figures")
    steps.update()
    steps.close()
    return metrics


def _object_metrics(head, test_ds) -> dict:
    """Per scenario object: its share inside the body mask; the arm's mask match where it touches the arm."""

    out = {}
    arm_near = ndimage.binary_dilation(test_ds.coverage > 0, np.ones((1, 5, 5), bool))
    for name, cov in test_ds.extra_coverage.items():
        touching = ((cov > 0) & arm_near).any((1, 2))
        apart = ~touching & head.arm_visible  # arm in view, object away from it: the fair comparison
        out[name] = {"share_in_body_mask": object_in_mask(head.pred_mask, cov)["share"]}
        out[name]["in_view"] = int(object_pixels(cov).any((1, 2)).sum())
        for key, sel in (("where_it_touches_the_arm", touching), ("arm_in_view_not_touching", apart)):
            out[name][f"mask_match_{key}"] = summarise(head.mask_match[sel]) if sel.any() else None
    return out


def _evaluation_figures(model, train_ds, test_ds, errors, fit, head, folder: Path) -> None:
    rng = np.random.default_rng(0)
    idx = random_subset(len(train_ds), 11, rng)  # fewer for a smaller set
    s_tr, e_tr = predict(model, train_ds.motor[idx])
    save_figure(results_figure(train_ds.images[idx], s_tr, e_tr, fit.threshold), folder / "fig4_results.png")
    save_figure(histogram_figure(errors, fit), folder / "fig5_histogram.png")
    t_idx = random_subset(len(test_ds), 6, rng)
    fig6 = evaluation_figure(
        test_ds.clean[t_idx],
        head.true_mask[t_idx],
        head.s_hat[t_idx],
        body_mask(head.e_hat[t_idx], fit.threshold),
        head.mask_match[t_idx],
        head.appearance_match[t_idx],
    )
    save_figure(fig6, folder / "fig6_evaluation.png")
    save_figure(sweep_figure(joint_sweeps(model), fit.threshold), folder / "fig7_sweep.png")
