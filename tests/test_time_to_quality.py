"""Time to quality on a tiny budget (real data, real training), and the LR warm-up it compares."""

import dataclasses
import itertools
import json
import time

import pytest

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
