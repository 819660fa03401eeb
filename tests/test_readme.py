"""The headline numbers in the README and the pages that repeat them come from metrics.json.

`data/pretrained/metrics.json` is what `bodyimage evaluate --run pretrained` writes; the README's
results table and every copy of the shipped model's test-set scores (mask match 89.3 %, appearance
97.9 % and the others below) in README.md, docs/, data/pretrained/README.md and the lessons' sources
must say what it says, formatted as the kit formats percentages. A number edited by hand, or left
behind when the model is retrained, fails here with the place and the value metrics.json gives.

Two checks:

- The README's results table: its pretrained column (and the paper's) is rebuilt from metrics.json
  and compared cell by cell.
- Every other copy is a registered claim in COPIES: a pattern with the words around the number and
  ``{v}`` where the number is. A sweep then looks for copies that are not registered: any percentage
  in those files that reads exactly as one of the headline values must sit inside a claim, so a new
  copy has to be registered (and so is checked) before it can be committed.

When a sentence that holds a copy is reworded, update its pattern in COPIES.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest

from bodyimage_lite.config import profile
from bodyimage_lite.formatting import mean_std, percent  # "89.3 %"; "89.3 ± 16.3 %" of a summary

ROOT = Path(__file__).resolve().parents[1]
METRICS = ROOT / "data" / "pretrained" / "metrics.json"
# the quick profile's scores on the same test set (docs/experiments.md, "Choosing the quick profile")
QUICK_METRICS = ROOT / "data" / "pretrained" / "quick" / "metrics.json"
# `make reproduce` in a fresh clone, its runs/quick/ kept (docs/speed.md, "The two commands, end to end")
REPRODUCED_METRICS = ROOT / "data" / "pretrained" / "quick" / "make_reproduce" / "metrics.json"
README = ROOT / "README.md"
# The files that repeat the headline numbers (the instructor notebooks are generated from the sources).
FILES = sorted(
    [
        README,
        ROOT / "data" / "pretrained" / "README.md",
        *(ROOT / "docs").glob("*.md"),
        *(ROOT / "notebooks").glob("*.py"),
    ]
)


def _metrics() -> dict:
    return json.loads(METRICS.read_text(encoding="utf-8"))


def _summaries(m: dict) -> dict:
    """The headline quantities of metrics.json, by the name the claims use."""
    return {
        "mask": m["mask_match"],
        "appearance": m["appearance_match"],
        "authors_mask": m["protocols"]["authors"]["mask_match"],
        "authors_appearance": m["protocols"]["authors"]["appearance_match"],
        "arm_in_view": m["mask_match_arm_visible"],
        "paper_T_mask": m["at_paper_threshold"]["kit"]["mask_match"],
        "log_mask": m["by_method"]["gmm-log"]["mask_match"],
    }


def _forms(m: dict) -> dict:
    """Every way a headline quantity is written: (name, form) -> the text."""
    out = {}
    for name, s in _summaries(m).items():
        out[name, "pm"] = mean_std(s)
        out[name, "mean"] = percent(s["mean"])
        out[name, "std"] = percent(s["std"])
    out["T", "value"] = f"{m['threshold']:.3f}"
    out["log_T", "value"] = f"{m['by_method']['gmm-log']['threshold']['threshold']:.3f}"
    return out


# The quantities whose every copy must be registered (the sweep), as a mean ± std or a mean; a
# std alone and T are left out, as "1.8 %" and 0.073 are also other things' numbers.
SWEPT = (
    "mask",
    "appearance",
    "authors_mask",
    "authors_appearance",
    "arm_in_view",
    "paper_T_mask",
    "log_mask",
)

# (file, pattern, quantity, form). In a pattern, {v} is the number checked, {n} any other number, {i} an
# integer; everything else is literal. Files are read with runs of whitespace as one space and, for
# .py sources, without the comment marks that start their markdown lines.
COPIES = [
    ("README.md", "reached under the kit's protocol ({v} against", "mask", "mean"),
    ("README.md", "not under the authors' ({v}), and its appearance", "authors_mask", "mean"),
    ("README.md", "its appearance match is not ({v} against", "appearance", "mean"),
    ("data/pretrained/README.md", "`threshold.json`: T = {v} from the paper's procedure", "T", "value"),
    (
        "data/pretrained/README.md",
        "choose anything): mask match {v}, appearance match {n} (paper:",
        "mask",
        "pm",
    ),
    (
        "data/pretrained/README.md",
        "choose anything): mask match {n}, appearance match {v} (paper:",
        "appearance",
        "pm",
    ),
    ("data/pretrained/README.md", "under the authors' protocol {v} and {n};", "authors_mask", "pm"),
    ("data/pretrained/README.md", "under the authors' protocol {n} and {v};", "authors_appearance", "pm"),
    ("data/pretrained/README.md", "where the arm is in view, mask match {v}.", "arm_in_view", "pm"),
    ("data/pretrained/README.md", "The log-domain GMM gives T = {v} and {n}.", "log_T", "value"),
    ("data/pretrained/README.md", "The log-domain GMM gives T = {n} and {v}.", "log_mask", "mean"),
    ("docs/authors_pipeline.md", "the paper's schedule on the same data scores {v}, and on", "mask", "mean"),
    (
        "docs/authors_pipeline.md",
        "the shipped model scores {v} instead of {n} (kit protocol)",
        "paper_T_mask",
        "mean",
    ),
    (
        "docs/authors_pipeline.md",
        "the shipped model scores {n} instead of {v} (kit protocol)",
        "mask",
        "mean",
    ),
    ("docs/experiments.md", "- mask match {v} and appearance match {n}, against the paper's", "mask", "pm"),
    (
        "docs/experiments.md",
        "- mask match {n} and appearance match {v}, against the paper's",
        "appearance",
        "pm",
    ),
    (
        "docs/experiments.md",
        "- {v} mask match over the {i} of {i} samples with the arm in view",
        "arm_in_view",
        "pm",
    ),
    ("docs/experiments.md", "- under the authors' protocol {v} and {n};", "authors_mask", "pm"),
    ("docs/experiments.md", "- under the authors' protocol {n} and {v};", "authors_appearance", "pm"),
    ("docs/experiments.md", "- at the paper's T = 0.056: {v} (kit protocol)", "paper_T_mask", "pm"),
    ("docs/experiments.md", "`gmm-log` puts T at {v} and scores", "log_T", "value"),
    ("docs/experiments.md", "`gmm-log` puts T at {n} and scores {v})", "log_mask", "pm"),
    ("docs/experiments.md", "The shipped model (5 M images, {v}), the previous", "mask", "mean"),
    ("docs/experiments.md", "5 M images pulled it: the shipped model, {v}.", "mask", "mean"),
    (
        "docs/experiments.md",
        "`bodyimage evaluate --run pretrained` gives {v}, above the paper's",
        "mask",
        "pm",
    ),
    ("docs/experiments.md", "Under the authors' protocol it is {v}, below the paper's", "authors_mask", "pm"),
    ("docs/experiments.md", "points. At the paper's T = 0.056: {v} (kit protocol)", "paper_T_mask", "mean"),
    ("docs/experiments.md", "**Not reached: the appearance.** {v} (authors' protocol", "appearance", "pm"),
    (
        "docs/experiments.md",
        "appearance.** {n} (authors' protocol {v}), against",
        "authors_appearance",
        "mean",
    ),
    ("docs/experiments.md", "{v} at the paper's 5 M (the shipped model)", "mask", "mean"),
    ("docs/fidelity.md", "**{v}** mask match and **{n}** appearance on the test set", "mask", "mean"),
    ("docs/fidelity.md", "**{n}** mask match and **{v}** appearance on the test set", "appearance", "mean"),
    ("docs/fidelity.md", "| T (GMM on 100 training states) | 0.056 | {v} |", "T", "value"),
    ("docs/fidelity.md", "| mask match, kit protocol | {n} | **{v}** |", "mask", "pm"),
    ("docs/fidelity.md", "| appearance match, kit protocol | {n} | **{v}** |", "appearance", "pm"),
    ("docs/fidelity.md", "| mask match, authors' protocol | | {v} |", "authors_mask", "pm"),
    ("docs/fidelity.md", "| appearance match, authors' protocol | | {v} |", "authors_appearance", "pm"),
    ("docs/fidelity.md", "| mask match at the paper's T = 0.056 (kit) | | {v} |", "paper_T_mask", "pm"),
    ("docs/fidelity.md", "| mask match, arm in view ({i} of {i}) | | {v} |", "arm_in_view", "pm"),
    ("docs/fidelity.md", "(the paper's schedule) scores {v} mask match under the kit's", "mask", "mean"),
    ("docs/fidelity.md", "above the paper's {n}; {v} under the authors' protocol", "authors_mask", "mean"),
    ("docs/fidelity.md", "below it; and {v} appearance (kit)", "appearance", "mean"),
    ("docs/fidelity.md", "The shipped model's {v} on the test set is 4 points", "authors_mask", "mean"),
    ("docs/fidelity.md", "under the first, its {v} 8 points under the second", "mask", "mean"),
    ("docs/scenarios.md", "the paper's schedule of 5 M images) scores {v} and {n} on its", "mask", "pm"),
    (
        "docs/scenarios.md",
        "the paper's schedule of 5 M images) scores {n} and {v} on its",
        "appearance",
        "pm",
    ),
    ("docs/teaching.md", "`--profile paper`; {v} mask match", "mask", "mean"),
    (
        "docs/teaching.md",
        "the two thresholds give {v} and {n} (`data/pretrained/metrics.json`)",
        "paper_T_mask",
        "mean",
    ),
    (
        "docs/teaching.md",
        "the two thresholds give {n} and {v} (`data/pretrained/metrics.json`)",
        "mask",
        "mean",
    ),
    (
        "docs/teaching.md",
        "(appearance match {v}, `bodyimage evaluate --run pretrained`",
        "appearance",
        "mean",
    ),
    ("docs/teaching.md", 'The printed values: {v} at T (§6: "at T = ', "mask", "mean"),
    ("docs/teaching.md", '0.073: network {v}")', "mask", "mean"),
    ("docs/teaching.md", "\") and {v} at the paper's 0.056", "paper_T_mask", "mean"),
    ("docs/teaching.md", "for the shipped model: 0.6 T {n}, 0.8 T {n}, 1.0 T {v},", "mask", "mean"),
    ("docs/teaching.md", "the log-domain GMM gives T = {v} and", "log_T", "value"),
    (
        "docs/teaching.md",
        "the log-domain GMM gives T = {n} and {v} (`data/pretrained/metrics.json`)",
        "log_mask",
        "mean",
    ),
    ("docs/teaching.md", "The mean ({v}) sits below the median", "mask", "mean"),
    ("docs/teaching.md", "The std ({v}) measures the distance", "mask", "std"),
    ("docs/teaching.md", "it scores {v} mask match on the 2000 test samples", "mask", "pm"),
    ("docs/teaching.md", "Under the authors' protocol it scores {v}, below.", "authors_mask", "mean"),
    ("docs/teaching.md", "Its appearance match, {v} (authors' protocol", "appearance", "mean"),
    (
        "docs/teaching.md",
        "Its appearance match, {n} (authors' protocol {v}), is",
        "authors_appearance",
        "mean",
    ),
    ("docs/teaching.md", "8000 samples at 60 × 80, reaches {v}).", "mask", "mean"),
    ("notebooks/03_network_training.py", "trained at on 2 threads; {v} mask match", "mask", "mean"),
    (
        "notebooks/03_network_training.py",
        "On the 2000 test samples it reaches {v} mask match",
        "mask",
        "mean",
    ),
]

NUMBER = r"\d+(?:\.\d+)?(?: ± \d+(?:\.\d+)?)? ?%|\d+\.\d+"
PERCENT = re.compile(r"(?<![\d.])\d+\.\d(?: ± \d+\.\d)? ?%")


def _read(path: Path) -> str:
    """The text as the patterns see it: whitespace runs as one space, a .py source's `# ` marks gone."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".py":
        text = re.sub(r"(?m)^# ?", "", text)
    return re.sub(r"\s+", " ", text)


def _pattern(claim: str) -> re.Pattern:
    parts = re.split(r"(\{[vni]\})", claim)
    out = []
    for part in parts:
        if part == "{v}":
            out.append(f"(?P<v>{NUMBER})")
        elif part == "{n}":
            out.append(f"(?:{NUMBER})")
        elif part == "{i}":
            out.append(r"\d[\d,]*")
        else:
            out.append(re.escape(part))
    return re.compile("".join(out))


def _results_table(text: str) -> tuple[dict, tuple[int, int]]:
    """The README's results table: {row label: [cells]}, and where it is in the (normalised) text."""
    raw = README.read_text(encoding="utf-8")
    start = raw.index("| | paper | pretrained model (`data/pretrained/`) |")
    end = raw.index("\n\n", start)
    rows = {}
    for line in raw[start:end].splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    flat = re.sub(r"\s+", " ", raw[start:end])
    at = text.index(flat)
    return rows, (at, at + len(flat))


def _column(m: dict, training: str) -> dict:
    """A model's cells of the README's results table, from its metrics.json: {row label: cell}."""
    s = _summaries(m)
    return {
        "training": training,
        "threshold T": f"{m['threshold']:.3f} (`{m['threshold_method']}`)",
        "mask match (IoU)": f"**{mean_std(s['mask'])}**",
        "appearance match": f"**{mean_std(s['appearance'])}**",
        "the same under the authors' protocol (mask, appearance)": (
            f"{mean_std(s['authors_mask'])}, {mean_std(s['authors_appearance'])}"
        ),
        f"mask match, arm in view ({s['arm_in_view']['n']} of {m['n_test']})": mean_std(s["arm_in_view"]),
        "with the log-domain GMM instead": f"T = {_forms(m)['log_T', 'value']}: {percent(s['log_mask']['mean'])}",
    }


def test_the_readme_results_table_is_metrics_json():
    """The paper's column is config.PAPER_RESULTS's, the pretrained model's column its metrics.json and
    the quick profile's column data/pretrained/quick/metrics.json, cell by cell."""
    m, quick = _metrics(), json.loads(QUICK_METRICS.read_text(encoding="utf-8"))
    p = m["paper"]
    cfg, qcfg = m["training"]["train_config"], quick["training"]["train_config"]
    images = qcfg["iterations"] * qcfg["batch_size"]
    columns = [
        _column(m, f"the paper's 5 M images ({cfg['iterations']:,} x {cfg['batch_size']})"),
        _column(
            quick,
            f"{images / 1e6:.2f} M images ({qcfg['iterations']:,} x {qcfg['batch_size']}), "
            f"{qcfg['filters']} filters",
        ),
    ]
    paper = {
        "mask match (IoU)": mean_std({"mean": p["mask_match_mean"], "std": p["mask_match_std"]}),
        "appearance match": mean_std({"mean": p["appearance_match_mean"], "std": p["appearance_match_std"]}),
        "threshold T": f"{p['threshold']}",
    }
    rows, _ = _results_table(_read(README))
    assert set(rows) == set(columns[0]) == set(columns[1]), (
        f"the README's results table has rows {sorted(rows)}; expected {sorted(columns[0])}"
    )
    for label, want in paper.items():
        assert rows[label][0] == want, (
            f"README results table, {label!r}, paper: {rows[label][0]!r}, not {want!r}"
        )
    for at, (name, column) in enumerate(zip(("pretrained", "quick"), columns), start=1):
        for label, want in column.items():
            assert rows[label][at] == want, (
                f"README results table, {label!r}, {name}: {rows[label][at]!r}, but its metrics.json gives {want!r}"
            )


def _not_the_quick_profiles(m: dict) -> dict:
    """The settings a metrics.json's run was trained with that differ from config.PROFILES["quick"]'s (all but
    where checkpoints are written): {setting: (the run's, the profile's)}."""
    trained = m["training"]["train_config"]
    quick = dataclasses.asdict(profile("quick"))
    return {
        k: (trained.get(k), v) for k, v in quick.items() if k != "checkpoint_every" and trained.get(k) != v
    }


def test_the_shipped_quick_scores_are_the_quick_profiles():
    """data/pretrained/quick/metrics.json was trained with config.PROFILES["quick"] (every setting but where
    checkpoints are written), so a changed profile cannot keep an old profile's numbers in the README."""
    differ = _not_the_quick_profiles(json.loads(QUICK_METRICS.read_text(encoding="utf-8")))
    assert not differ, (
        f"data/pretrained/quick/metrics.json was trained with other settings (its, the profile's): {differ}"
    )


def test_the_readmes_fresh_clone_scores_are_make_reproduces():
    """The README's sentence on what `make reproduce` scored in a fresh clone is the kept run's metrics.json,
    and that run trained the quick profile's settings."""
    m = json.loads(REPRODUCED_METRICS.read_text(encoding="utf-8"))
    s = _summaries(m)
    want = f"it scored {mean_std(s['mask'])} and {mean_std(s['appearance'])}"
    assert want in " ".join(_read(README).split()), (
        f"README.md no longer says {want!r} (the kept run's scores)"
    )
    differ = _not_the_quick_profiles(m)
    assert not differ, (
        f"data/pretrained/quick/make_reproduce/ was trained with other settings (its, the profile's): {differ}"
    )


@pytest.mark.parametrize(
    ("path", "claim", "name", "form"), COPIES, ids=[f"{c[0]}:{c[1][:40]}" for c in COPIES]
)
def test_each_copy_of_a_headline_number_is_metrics_json(path, claim, name, form):
    want = _forms(_metrics())[name, form]
    found = [hit.group("v") for hit in _pattern(claim).finditer(_read(ROOT / path))]
    assert found, (
        f"{path}: no text reads {claim!r} any more: if the sentence was reworded, update its pattern in "
        f"tests/test_readme.py (COPIES); if its number was edited, metrics.json gives {want!r}"
    )
    wrong = [v for v in found if v != want]
    assert not wrong, f"{path}: {claim!r} says {wrong[0]!r}, but data/pretrained/metrics.json gives {want!r}"


# Another run's number that equals a headline number by chance (file, literal text around it): not a copy.
COINCIDENCES = [
    ("docs/experiments.md", "82.8 % / 97.1 %, T = 0.097 (120 min)"),  # ema at 308 k; the shipped gmm-log mask
    ("docs/experiments.md", "ema's 82.0 and 82.8 %)"),  # ema at 264 and 308 k, beside cosine
    ("docs/experiments.md", "(159 min) | 82.8 % |"),  # ema seed 0 at 308 k, beside seed 1
    ("docs/experiments.md", "the two seeds' mean (82.8 %)"),  # ema's mean at 352 k
    ("docs/experiments.md", "| 82.8 % (seed 0 83.7 %"),  # the same, in the table of levers
    ("docs/experiments.md", "| 82.8 % (seed 0 83.5 %"),  # cosine's two seeds' mean, in the table of levers
    ("docs/experiments.md", "82.8 % / 97.1 %, T = 0.103 (75 min)"),  # filters16-cosine at 528 k
    ("docs/experiments.md", "82.8 % / 97.2 %, T = 0.085 (87 min)"),  # and at 616 k
]


def test_every_copy_of_a_headline_number_is_registered():
    for rel, context in COINCIDENCES:  # a stale exemption would hide nothing, so it must still be there
        assert context in _read(ROOT / rel), f"{rel} no longer has {context!r}: take it out of COINCIDENCES"
    forms = _forms(_metrics())
    headline = {text: name for (name, form), text in forms.items() if name in SWEPT and form != "std"}
    loose = []
    for path in FILES:
        rel = path.relative_to(ROOT).as_posix()
        text = _read(path)
        covered = [
            hit.span("v") for claim in COPIES if claim[0] == rel for hit in _pattern(claim[1]).finditer(text)
        ]
        if path == README:
            covered.append(_results_table(text)[1])
        covered += [
            (m.start(), m.end()) for f, c in COINCIDENCES if f == rel for m in re.finditer(re.escape(c), text)
        ]
        for hit in PERCENT.finditer(text):
            if hit.group() in headline and not any(a <= hit.start() < b for a, b in covered):
                loose.append(f"{rel}: ...{text[max(0, hit.start() - 60) : hit.end() + 20]}...")
    assert not loose, (
        "copies of the shipped model's headline numbers that tests/test_readme.py does not check; "
        "add each to COPIES (or take it out):\n" + "\n".join(loose)
    )
