"""Evaluate a trained model as the paper does: T from training motor states, metrics on a test set.

Also where a model is found by name (a run folder, a model file, or ``pretrained``) and where
its threshold is kept (``threshold.json`` beside ``model.pt``).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import PAPER_RESULTS, ThresholdConfig
from .inference import body_mask, predict, threshold_states
from .metrics import appearance_match, mask_match, summarise
from .model import ModelConfig, ModelFileError, load_model
from .threshold import ThresholdError, choose_auto, fit_threshold

REPO_ROOT = Path(__file__).resolve().parent.parent
PRETRAINED = REPO_ROOT / "data" / "pretrained"


def model_path(name) -> Path:
    """``pretrained`` | a run folder | a model.pt file -> the model file's path."""
    if str(name) == "pretrained":
        p = PRETRAINED / "model.pt"
        if not p.exists():
            raise ModelFileError(f"the pretrained model is missing ({p}); restore data/pretrained/ from git")
        return p
    p = Path(name)
    if p.is_dir():
        p = p / "model.pt"
    if not p.exists():
        raise ModelFileError(f"no model at {p}: give a run folder made by `bodyimage train`, a model.pt, "
                             "or `pretrained`")
    return p


def load_threshold(model_file: Path) -> dict | None:
    """The threshold record saved beside a model file, or None."""
    p = Path(model_file).parent / "threshold.json"
    return json.loads(p.read_text()) if p.exists() else None


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True))
    os.replace(tmp, path)


def compute_threshold(model, train_motor, cfg: ThresholdConfig = ThresholdConfig()):
    """The paper's procedure: predicted errors of ``cfg.n_states`` random training motor states,
    a GMM (``cfg.method``), T. Returns (ThresholdResult, the errors used (n, h, w, 3))."""
    _, errors = predict(model, threshold_states(train_motor, cfg.n_states, cfg.seed))
    return fit_threshold(errors, cfg.method, n_init=cfg.n_init, seed=cfg.seed, log_eps=cfg.log_eps), errors


def save_threshold(model, train_motor, model_file: Path, cfg: ThresholdConfig = ThresholdConfig(method="auto")):
    """Compute T for a freshly trained model and write threshold.json beside it; returns the record."""
    try:
        result, _ = compute_threshold(model, train_motor, cfg)
        record = result.as_dict()
    except ThresholdError as e:
        record = {"threshold": None, "method": cfg.method, "error": str(e)}
    record.update(n_states=cfg.n_states, seed=cfg.seed)
    _write_json(Path(model_file).parent / "threshold.json", record)
    return record


@dataclass
class TestScores:
    """Per-sample measures on a test set and what they were computed from.

    s_hat, e_hat (N, h, w, 3) float32; pred_mask (N, h, w, 3) bool; true_mask (N, h, w) bool;
    clean (N, h, w, 3) float32 in [0, 1]; mask_match, appearance_match (N,) float; threshold T.
    """

    s_hat: np.ndarray
    e_hat: np.ndarray
    pred_mask: np.ndarray
    true_mask: np.ndarray
    clean: np.ndarray
    mask_match: np.ndarray
    appearance_match: np.ndarray
    threshold: float

    @property
    def arm_visible(self) -> np.ndarray:
        return self.true_mask.any((1, 2))


def score_predictions(s_hat, e_hat, threshold: float, test_ds) -> TestScores:
    """The paper's two measures for every test sample, from predictions (N, h, w, 3) and T."""
    pred = body_mask(e_hat, threshold)
    true = test_ds.body_mask()
    clean = test_ds.clean.astype(np.float32) / 255.0
    return TestScores(s_hat, e_hat, pred, true, clean, mask_match(pred, true),
                      appearance_match(s_hat, clean, pred, true), float(threshold))


def evaluate(model_name, test_ds, train_ds, out=None, method: str = "auto", figures: bool = True,
             progress: bool = True) -> dict:
    """Compute T from ``train_ds`` (both GMMs), metrics on ``test_ds``, figures; write metrics.json.

    Returns the metrics dict. ``method`` picks which threshold the headline numbers use.
    """
    from tqdm.auto import tqdm

    mfile = model_path(model_name)
    h, w = test_ds.size
    model, extra = load_model(mfile, expect=ModelConfig(height=h, width=w))
    if train_ds.size != test_ds.size:
        raise ValueError(f"training data are {train_ds.size}, test data {test_ds.size}: use one size")
    out = Path(out) if out else mfile.parent
    out.mkdir(parents=True, exist_ok=True)
    steps = tqdm(total=4, desc="evaluating", disable=not progress)
    _, errors = predict(model, threshold_states(train_ds.motor))
    steps.update()
    thresholds, failures = {}, {}
    for m in ("gmm", "gmm-log"):
        try:
            thresholds[m] = fit_threshold(errors, m)
        except ThresholdError as e:
            failures[m] = str(e)
    if method == "auto":
        chosen = choose_auto(thresholds, failures)
    else:
        if method not in thresholds:
            raise ThresholdError(failures.get(method, f"unknown threshold method {method!r}"))
        chosen = method
    steps.update()
    s_hat, e_hat = predict(model, test_ds.motor)
    per_method = {}
    for m, r in thresholds.items():
        sc = score_predictions(s_hat, e_hat, r.threshold, test_ds)
        per_method[m] = {"threshold": r.as_dict(), "mask_match": summarise(sc.mask_match),
                         "appearance_match": summarise(sc.appearance_match),
                         "_mm": sc.mask_match, "_am": sc.appearance_match}
    steps.update()
    head = per_method[chosen]
    visible = test_ds.body_mask().any((1, 2))
    metrics = {
        "model": str(mfile), "test_set": str(test_ds.path), "train_set": str(train_ds.path),
        "n_test": len(test_ds), "threshold_method": chosen, "threshold": head["threshold"]["threshold"],
        "mask_match": head["mask_match"], "appearance_match": head["appearance_match"],
        "mask_match_arm_visible": summarise(head["_mm"][visible]) if visible.any() else None,
        "by_method": {m: {k: v for k, v in d.items() if not k.startswith("_")} for m, d in per_method.items()},
        "threshold_failures": failures, "paper": PAPER_RESULTS, "training": extra,
    }
    _write_json(out / "metrics.json", metrics)
    np.savez(out / "per_sample_metrics.npz", mask_match=head["_mm"], appearance_match=head["_am"])
    if figures:
        _evaluation_figures(model, train_ds, test_ds, errors, thresholds[chosen], s_hat, e_hat,
                            head["_mm"], head["_am"], out / "figures")
    steps.update()
    steps.close()
    return metrics


def _evaluation_figures(model, train_ds, test_ds, errors, result, s_hat, e_hat, mm, am, folder: Path) -> None:
    from .figures import evaluation_figure, histogram_figure, results_figure, save_figure, sweep_figure

    rng = np.random.default_rng(0)
    idx = rng.choice(len(train_ds), 11, replace=False)
    s_tr, e_tr = predict(model, train_ds.motor[idx])
    save_figure(results_figure(train_ds.images[idx], s_tr, e_tr, result.threshold), folder / "fig4_results.png")
    save_figure(histogram_figure(errors, result), folder / "fig5_histogram.png")
    t_idx = rng.choice(len(test_ds), 6, replace=False)
    pm = body_mask(e_hat[t_idx], result.threshold)
    save_figure(evaluation_figure(test_ds.clean[t_idx], test_ds.body_mask()[t_idx], s_hat[t_idx], pm,
                                  mm[t_idx], am[t_idx]), folder / "fig6_evaluation.png")
    save_figure(sweep_figure(model, result.threshold), folder / "fig7_sweep.png")


def results_table(metrics: dict) -> str:
    """A markdown table of the kit's numbers beside the paper's."""
    p = metrics["paper"]
    rows = ["| | paper | this run |", "|---|---|---|",
            f"| threshold T | {p['threshold']} | {metrics['threshold']:.3f} ({metrics['threshold_method']}) |",
            f"| mask match (IoU) | {p['mask_match_mean']:.1%} ± {p['mask_match_std']:.1%} | "
            f"{metrics['mask_match']['mean']:.1%} ± {metrics['mask_match']['std']:.1%} |",
            f"| appearance match | {p['appearance_match_mean']:.1%} ± {p['appearance_match_std']:.1%} | "
            f"{metrics['appearance_match']['mean']:.1%} ± {metrics['appearance_match']['std']:.1%} |"]
    for m, d in metrics["by_method"].items():
        rows.append(f"| with `{m}` (T = {d['threshold']['threshold']:.3f}) | | mask {d['mask_match']['mean']:.1%}, "
                    f"appearance {d['appearance_match']['mean']:.1%}; {d['threshold']['diagnosis']} |")
    return "\n".join(rows).replace("%", " %")
