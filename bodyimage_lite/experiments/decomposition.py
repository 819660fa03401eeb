"""The gap decomposed: which components a model gets wrong, and whether the data allowed better.

At the same postures as :mod:`bodyimage_lite.experiments.ceiling` (e* from K composites of each render), the
model predicts ê; both are thresholded at the model's own T (from training states, never from these
postures) and scored against the kit's ground truth. Each wrong component (a pixel's R, G or B) falls in
one class:

- ``body interior``: a component the arm covers fully (coverage 1) with ê > T: missed body;
- ``body outline``: covered at least half but not fully (a mixed pixel counted as body), ê > T;
- ``world outline``: covered less than half but more than nothing, ê <= T;
- ``world``: not covered at all, ê <= T: the world predicted too well.

Each class is split again by whether e* <= T gets that component right: where it does, the data
allowed it and the network has not learnt it (the learning gap); where it does not, no predictor of
the image from the motor state could (the data's limit). Mask match is also tabled by arm size, and the
appearance match is split where it is lost: inside the body (coverage 1) and on its outline (mixed
pixels), for the network's ŝ and for the data's median image.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bodyimage_lite import figures
from bodyimage_lite.config import arm_for
from bodyimage_lite.experiments.ceiling import ceiling_samples
from bodyimage_lite.formatting import percent
from bodyimage_lite.inference import predict
from bodyimage_lite.masks import body_mask, fully_covered, true_mask
from bodyimage_lite.metrics import appearance_match, mask_match
from bodyimage_lite.runs import open_model, recorded_path, write_json, write_text

CLASSES = ("body interior", "body outline", "world outline", "world")
# Arm sizes: the share of the image's pixels that are body in the ground truth.
ARM_SIZES = ((0.0, 0.0, "no arm"), (0.0, 0.02, "up to 2 %"), (0.02, 0.10, "2-10 %"), (0.10, 1.0, "over 10 %"))


def classify(coverage: np.ndarray, pred: np.ndarray) -> dict[str, np.ndarray]:
    """The wrong components of a predicted mask, by class.

    coverage (N, h, w) float in [0, 1]; pred (N, h, w, 3) bool -> {class: (N, h, w, 3) bool}.
    """
    cov = np.broadcast_to(np.asarray(coverage)[..., None], pred.shape)
    truth = true_mask(cov)
    return {
        "body interior": truth & ~pred & fully_covered(cov),
        "body outline": truth & ~pred & ~fully_covered(cov),
        "world outline": ~truth & pred & (cov > 0.0),
        "world": ~truth & pred & (cov == 0.0),
    }


def decompose(coverage, e_hat, e_star, threshold: float) -> dict:
    """Counts of each class (share of all components), split by whether e* <= T was right there.

    coverage (N, h, w); e_hat, e_star (N, h, w, 3) -> {class: {"share", "ceiling_right", "ceiling_wrong"}}
    plus "total_wrong" for the network and for the ceiling (shares of all components).
    """
    net = body_mask(e_hat, threshold)
    best = body_mask(e_star, threshold)
    net_wrong, best_wrong = classify(coverage, net), classify(coverage, best)
    n = net.size
    out = {}
    for name in CLASSES:
        wrong = net_wrong[name]
        out[name] = {
            "share": float(wrong.sum() / n),
            "ceiling_right": float((wrong & ~best_wrong[name]).sum() / n),
            "ceiling_wrong": float((wrong & best_wrong[name]).sum() / n),
        }
    out["total_wrong"] = {
        "network": float(sum(v.sum() for v in net_wrong.values()) / n),
        "ceiling": float(sum(v.sum() for v in best_wrong.values()) / n),
    }
    return out


def by_arm_size(coverage, e_hat, e_star, threshold: float) -> list[dict]:
    """Mean mask match of the network and of the ceiling in each arm-size bin (:data:`ARM_SIZES`)."""
    truth = true_mask(coverage)
    share = truth.mean((1, 2))
    net = mask_match(body_mask(e_hat, threshold), truth)
    best = mask_match(body_mask(e_star, threshold), truth)
    rows = []
    for lo, hi, label in ARM_SIZES:
        sel = share == 0 if hi == 0 else (share > lo) & (share <= hi)
        rows.append(
            {
                "arm size": label,
                "n": int(sel.sum()),
                "network": float(net[sel].mean()) if sel.any() else None,
                "ceiling": float(best[sel].mean()) if sel.any() else None,
            }
        )
    return rows


def appearance_split(coverage, clean, s_hat, e_hat, threshold: float) -> dict:
    """Where the appearance match is lost: the components of the intersection of the mask ê <= T with
    the ground truth, split into the body's interior (coverage 1) and its outline (coverage in [0.5, 1)).

    coverage (N, h, w); clean (N, h, w, 3) float in [0, 1] (the image before composition); s_hat, e_hat
    (N, h, w, 3). Returns {"appearance_match": mean over samples, "interior"/"outline": {"share": the
    class's share of the intersection's components, "mean_error": mean |ŝ - s| there, "error_share": the
    class's share of the summed |ŝ - s|}}. The same call with the median image and e* gives the ceiling's.
    """
    cov = np.broadcast_to(np.asarray(coverage)[..., None], np.shape(e_hat))
    truth = true_mask(cov)
    pred = body_mask(e_hat, threshold)
    inter = pred & truth
    diff = np.abs(np.asarray(s_hat, np.float64) - np.asarray(clean, np.float64))
    total = float(diff[inter].sum())
    out = {"appearance_match": float(appearance_match(s_hat, clean, pred, truth).mean())}
    for name, where in (("interior", inter & fully_covered(cov)), ("outline", inter & ~fully_covered(cov))):
        n = int(where.sum())
        out[name] = {
            "share": n / max(int(inter.sum()), 1),
            "mean_error": float(diff[where].mean()) if n else None,
            "error_share": float(diff[where].sum()) / total if total > 0 else None,
        }
    return out


def _pct(v) -> str:
    return "" if v is None else percent(v)  # an empty cell where a class has no components


def _cell(part: dict) -> str:
    err = "" if part["mean_error"] is None else f"{part['mean_error']:.3f}"
    return f"{_pct(part['share'])}, {err}, {_pct(part['error_share'])}"


def _table(result: dict) -> str:
    d, t = result["classes"], result["threshold"]
    lines = [
        f"Wrong components at the model's T = {t:.3f}, as a share of all components "
        f"({result['settings']['postures']} postures, e* from {result['settings']['k']} backgrounds each):",
        "",
        "| class | network wrong | of which the ceiling gets right (learnable) | of which the ceiling gets wrong too |",
        "|---|---|---|---|",
    ]
    for name in CLASSES:
        c = d[name]
        lines.append(
            f"| {name} | {percent(c['share'], 2)} | {percent(c['ceiling_right'], 2)} | {percent(c['ceiling_wrong'], 2)} |"
        )
    tw = d["total_wrong"]
    right, wrong = (sum(d[name][key] for name in CLASSES) for key in ("ceiling_right", "ceiling_wrong"))
    lines += [
        f"| **all** | **{percent(tw['network'], 2)}** | **{percent(right, 2)}** | {percent(wrong, 2)} |",
        "",
        f"The ceiling's own wrong components, whatever the network does there: {percent(tw['ceiling'], 2)}.",
        "",
    ]
    lines += ["| arm size | postures | network mask match | ceiling mask match |", "|---|---|---|---|"]
    for r in result["arm_sizes"]:
        lines.append(f"| {r['arm size']} | {r['n']} | {_pct(r['network'])} | {_pct(r['ceiling'])} |")
    a = result.get("appearance")
    if a:
        lines += [
            "",
            "Where the appearance match is lost (components of the mask's intersection with the ground truth;"
            " mean |ŝ - s| there, and that class's share of the summed error):",
            "",
            "| | appearance match | interior: share, mean error, of the error | outline: share, mean error, of the error |",
            "|---|---|---|---|",
        ]
        for who, label in (("network", "network (ŝ, ê <= T)"), ("ceiling", "ceiling (median, e* <= T)")):
            r = a[who]
            cells = [_cell(r[c]) for c in ("interior", "outline")]
            lines.append(f"| {label} | {percent(r['appearance_match'])} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def run_decomposition(
    model_name, out, n_postures: int = 200, k: int = 64, seed: int = 2, progress=True
) -> dict:
    """``bodyimage decompose``: e* at ``n_postures`` random postures (seed 2: validation postures,
    not the test set's), the model's ê there, the classes and arm sizes; writes ``decomposition.json``,
    ``decomposition.md`` and ``decomposition.png`` (ê against e*) into ``out``. Returns the JSON's dict."""
    opened = open_model(model_name)  # its mask e_hat <= T is compared with the ceiling's: T is needed
    model, t, path = opened.model, opened.threshold, opened.model_file
    ds, median, e_star = ceiling_samples(
        n_postures, seed=seed, arm=arm_for(model.config.joints), k=k, progress=progress
    )
    s_hat, e_hat = predict(model, ds.motor)
    clean = ds.clean.astype(np.float32) / 255.0
    result = {
        "model": recorded_path(path),
        "threshold": t,
        "settings": {"postures": n_postures, "k": k, "seed": seed, "backgrounds": "mixed"},
        "classes": decompose(ds.coverage, e_hat, e_star, t),
        "arm_sizes": by_arm_size(ds.coverage, e_hat, e_star, t),
        "appearance": {
            "network": appearance_split(ds.coverage, clean, s_hat, e_hat, t),
            "ceiling": appearance_split(ds.coverage, clean, median, e_star, t),
        },
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "decomposition.json", result)
    write_text(out / "decomposition.md", _table(result))
    fig = figures.error_vs_ceiling_figure(e_hat, e_star, ds.coverage, t)
    figures.save_figure(fig, out / "decomposition.png")
    return result
