"""Time to quality on a tiny budget (real data, real training), and the LR warm-up it compares."""

import dataclasses
import itertools
import json
import re
import time
from pathlib import Path

import pytest

from bodyimage_lite import cli
from bodyimage_lite.config import SettingError, profile
from bodyimage_lite.experiments import sweep
from bodyimage_lite.experiments import time_to_quality as ttq
from bodyimage_lite.schedules import lr_at
from bodyimage_lite.training import train


def test_warmup_rises_to_the_peak_then_falls_as_before():
    cfg = profile("quick", iterations=1000, warmup_fraction=0.1)
    lrs = [lr_at(cfg, i) for i in range(cfg.iterations)]
    assert lrs[0] == pytest.approx(cfg.lr_start / 100)
    assert max(lrs) == pytest.approx(cfg.lr_start) and lrs.index(max(lrs)) in (99, 100)
    assert lrs[-1] == pytest.approx(cfg.lr_end)
    assert all(a < b for a, b in itertools.pairwise(lrs[:100]))  # the warm-up rises
    assert all(a >= b for a, b in itertools.pairwise(lrs[100:]))  # then the LR falls
    plain = dataclasses.replace(cfg, warmup_fraction=0.0)
    assert lr_at(plain, 0) == cfg.lr_start and lr_at(plain, 999) == pytest.approx(cfg.lr_end)


def test_curves_are_written_scored_on_validation_and_continue(small_dataset_path, tmp_path):
    schedules = (
        ttq.Schedule("a", "plain"),
        ttq.Schedule("b", "warm", {"warmup_fraction": 0.5, "batch_size": 16}),
    )
    kw = dict(out=tmp_path / "t", images=64, points=2, schedules=schedules, progress=False, workers=2)
    results = ttq.run_time_to_quality(small_dataset_path, small_dataset_path, **kw)
    assert set(results["curves"]) == {"plain", "warm"}
    plain, warm = results["curves"]["plain"], results["curves"]["warm"]
    assert plain["iteration"] == [1, 2] and warm["iteration"] == [2, 4]  # 64 images of 32, of 16
    assert 0 < plain["minutes"][0] <= plain["minutes"][1]
    assert all(m is None or 0 <= m <= 1 for m in plain["mask_match"] + warm["mask_match"])
    assert (tmp_path / "t" / "time_to_quality.png").stat().st_size > 10_000
    stamp = (tmp_path / "t" / "a" / "model.pt").stat().st_mtime_ns
    ttq.run_time_to_quality(small_dataset_path, small_dataset_path, **kw)  # nothing is retrained
    assert (tmp_path / "t" / "a" / "model.pt").stat().st_mtime_ns == stamp
    with pytest.raises(SettingError, match="another budget"):
        ttq.run_time_to_quality(small_dataset_path, small_dataset_path, **{**kw, "images": 128})


def test_a_warmup_fraction_outside_the_run_is_refused(small_dataset, tmp_path):
    with pytest.raises(SettingError, match="warmup_fraction"):
        train(small_dataset, tmp_path / "r", profile("ci", warmup_fraction=1.0), progress=False)


def test_each_seed_is_its_own_curve_and_folder(small_dataset_path, tmp_path):
    kw = dict(out=tmp_path / "t", images=32, points=1, progress=False, workers=2)
    results = ttq.run_time_to_quality(
        small_dataset_path, small_dataset_path, schedules=(ttq.Schedule("a", "plain"),), seeds=(0, 3), **kw
    )
    assert set(results["curves"]) == {"plain", "plain, seed 3"}
    assert (tmp_path / "t" / "a" / "model.pt").exists() and (tmp_path / "t" / "a-seed3" / "model.pt").exists()
    seeds = {
        json.loads((tmp_path / "t" / k / "config.json").read_text())["train"]["seed"]
        for k in ("a", "a-seed3")
    }
    assert seeds == {0, 3}
    with pytest.raises(SettingError, match="seeds"):
        ttq.run_time_to_quality(small_dataset_path, small_dataset_path, seeds=(), **kw)


def test_a_curve_interrupted_between_points_keeps_its_minutes(small_dataset, tmp_path, monkeypatch):
    spec = sweep.RunSpec("plain", 0, str(tmp_path / "r"), None, None, {"profile": "ci"}, stops=(10, 20))
    cfg = spec.config()
    real_train, calls = sweep.train_or_resume, []

    def interrupted_once(*args, **kw):
        calls.append(kw["until"])
        if len(calls) == 1:  # the first sitting: some training, then Ctrl-C (a checkpoint is written)
            real_train(*args, **{**kw, "until": 5})
            end = time.process_time() + 0.3
            while time.process_time() < end:
                pass
            raise KeyboardInterrupt
        return real_train(*args, **kw)

    monkeypatch.setattr(sweep, "train_or_resume", interrupted_once)
    with pytest.raises(KeyboardInterrupt):
        sweep._curve(spec, cfg, small_dataset, small_dataset)
    carried = json.loads((tmp_path / "r" / "curve.json").read_text())["carried_minutes"]
    assert carried >= 0.3 / 60
    curve = sweep._curve(spec, cfg, small_dataset, small_dataset)  # the next sitting resumes from iteration 5
    assert curve["iteration"] == [10, 20] and curve["minutes"][0] >= carried
    assert "carried_minutes" not in curve


def test_every_schedule_is_a_valid_change_of_the_experiments_base():
    """Each curve's settings are TrainConfig fields with allowed values, and differ from the experiments'
    base profile, ``quick32`` (but the baseline, which changes nothing); keys are unique run folders."""
    keys = [s.key for s in ttq.SCHEDULES]
    assert len(set(keys)) == len(keys) and keys[0] == "quick" and not ttq.SCHEDULES[0].train
    quick = profile("quick32")
    for s in ttq.SCHEDULES[1:]:
        cfg = profile("quick32", **s.train)  # a field that is not one raises here
        assert all(getattr(cfg, k) == v != getattr(quick, k) for k, v in s.train.items()), s.key


def test_a_run_log_names_its_seed_once():
    """A seed's curve is named for its seed ("ema, seed 1"); its log label does not say it twice."""
    spec = sweep.RunSpec("ema, seed 1", 1, "r", None, None, {})
    assert spec.label == "ema, seed 1"
    assert sweep.RunSpec("ema", 0, "r", None, None, {}).label == "ema, seed 0"


def _sweep_file(path, images, points, names):
    curve = {
        "iteration": [1],
        "minutes": [1.0],
        "mask_match": [0.8],
        "appearance_match": [0.97],
        "died": None,
    }
    path.write_text(json.dumps({"images": images, "points": points, "curves": dict.fromkeys(names, curve)}))
    return path


def test_a_curve_is_keyed_by_its_run_folder():
    assert ttq.curve_key("16 filters") == "filters16"
    assert ttq.curve_key("16 filters, seed 1") == "filters16-seed1"
    assert ttq.curve_key("16 filters, cosine LR, seed 12") == "filters16-cosine-seed12"
    assert ttq.curve_key("mine") == "mine"  # a curve of a schedule the kit does not have


def test_curves_of_two_budgets_are_drawn_together_by_key(tmp_path):
    short = _sweep_file(
        tmp_path / "a.json", 352_000, 8, ["quick: LR 2e-3, batch 32", "cosine LR 2e-3 -> 1e-5"]
    )
    longer = _sweep_file(tmp_path / "b.json", 1_056_000, 12, ["16 filters", "16 filters, seed 1"])
    results = ttq.combine_curves([short, longer], ["filters16-seed1", "quick"])
    assert (results["images"], results["points"]) == (352_000, 8)  # the first file's budget
    assert list(results["curves"]) == ["16 filters, seed 1 (1056 k images)", "quick: LR 2e-3, batch 32"]
    assert results["curves"]["quick: LR 2e-3, batch 32"]["points"] == 8
    assert results["curves"]["16 filters, seed 1 (1056 k images)"]["images"] == 1_056_000
    assert len(ttq.combine_curves([short, longer])["curves"]) == 4  # all, file by file
    with pytest.raises(
        SettingError, match=r"no curve filters16-cosine in .*they hold quick, cosine, filters16"
    ):
        ttq.combine_curves([short, longer], ["quick", "filters16-cosine"])
    with pytest.raises(SettingError, match=r"curve quick is in .*a\.json and in .*a\.json"):
        ttq.combine_curves([short, short])
    with pytest.raises(SettingError, match=r"missing\.json does not exist; a sweep writes it"):
        ttq.combine_curves([short, tmp_path / "missing.json"])
    (tmp_path / "metrics.json").write_text(json.dumps({"mask_match_mean": 0.8}))
    with pytest.raises(SettingError, match=r"metrics\.json is not a sweep's time_to_quality\.json"):
        ttq.combine_curves([tmp_path / "metrics.json"])
    (tmp_path / "t.png").write_bytes(b"\x89PNG\r\n\x1a\n\xff")
    with pytest.raises(SettingError, match=r"t\.png is not a sweep's"):
        ttq.combine_curves([tmp_path / "t.png"])


def test_the_docs_time_to_quality_figures_commands_find_their_curves():
    """Each `bodyimage time-to-quality-figure ...` in docs/experiments.md names shipped files and curves."""
    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "experiments.md").read_text()
    commands = re.findall(r"`bodyimage\s+time-to-quality-figure\s+([^`]+)`", text)
    assert commands
    for command in commands:
        args = cli.build_parser().parse_args(["time-to-quality-figure", *command.split()])
        results = ttq.combine_curves([root / f for f in args.files], args.curves)
        assert len(results["curves"]) == len(args.curves or results["curves"]) > 0
        assert (root / args.out).exists()


@pytest.mark.parametrize("budget", ["352k", "1056k"])
def test_the_docs_time_to_quality_tables_are_the_shipped_curves(budget):
    """Every point of a shipped curve at the quick profile's budgets is a row of docs/experiments.md, as
    the table writes it: mask / appearance on validation, T, training CPU minutes."""
    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "experiments.md").read_text().replace("**", "")
    sweep = json.loads((root / f"data/pretrained/time_to_quality/time_to_quality_{budget}.json").read_text())
    for name, c in sweep["curves"].items():
        points = zip(c["mask_match"], c["appearance_match"], c["threshold"], c["minutes"], strict=True)
        for mask, appearance, t, minutes in points:
            if mask is not None:
                row = f"{100 * mask:.1f} % / {100 * appearance:.1f} %, T = {t:.3f} ({minutes:.0f} min)"
                assert row in text, f"{name}: {row}"
