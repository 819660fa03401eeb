"""The lessons' helpers: small data sets generated once and reused; analyses the notebooks show."""
import numpy as np
import pytest

from bodyimage_lite import lessons
from bodyimage_lite.config import ModelConfig
from bodyimage_lite.metrics import mask_match


@pytest.fixture
def tiny_sizes(monkeypatch):
    monkeypatch.setattr(lessons, "FAST_SIZES", (12, 6))


def test_fast_data_are_generated_then_reused(tmp_path, tiny_sizes, capsys):
    train, test = lessons.lesson_data(fast=True, cache_dir=tmp_path, progress=False)
    first = capsys.readouterr().out
    assert "generated now" in first and str(tmp_path) in first
    assert (len(train), len(test)) == (12, 6)
    assert train.meta["seed"] == 0 and test.meta["seed"] == 1
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["test_n6_seed1.npz", "train_n12_seed0.npz"]
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()}

    train2, test2 = lessons.lesson_data(fast=True, cache_dir=tmp_path, progress=False)
    assert "reused" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == stamps  # not written again
    assert np.array_equal(train2.images, train.images) and np.array_equal(test2.motor, test.motor)


def test_a_broken_cache_file_is_made_again(tmp_path, tiny_sizes, capsys):
    (tmp_path / "train_n12_seed0.npz").write_bytes(b"not a zip")
    train, _ = lessons.lesson_data(fast=True, cache_dir=tmp_path, progress=False)
    assert len(train) == 12
    assert "generated now" in capsys.readouterr().out


def test_fast_follows_the_environment(monkeypatch):
    monkeypatch.setenv("BODYIMAGE_FAST", "1")
    assert lessons.is_fast()
    monkeypatch.setenv("BODYIMAGE_FAST", "0")
    assert not lessons.is_fast()


@pytest.fixture(scope="module")
def ci_run(tmp_path_factory, small_dataset):
    """One 'ci' lesson model, trained once for this module."""
    run = tmp_path_factory.mktemp("lesson_run") / "run"
    return run, lessons.lesson_model(small_dataset, fast=True, run_dir=run, prefer_pretrained=False, progress=False)


def test_lesson_model_trains_once_then_reuses(ci_run, small_dataset):
    run, lm = ci_run
    model, T, source = lm
    assert "trained now" in source and "ci" in source
    assert np.isfinite(T) and T >= 0
    assert (run / "lesson_threshold.json").exists() or lm.threshold_record.get("threshold") is not None
    stamp = (run / "model.pt").stat().st_mtime_ns
    again = lessons.lesson_model(small_dataset, fast=True, run_dir=run, prefer_pretrained=False, progress=False)
    assert "reused" in again.source and again.threshold == T
    assert (run / "model.pt").stat().st_mtime_ns == stamp


def test_layer_table_accounts_for_every_parameter():
    rows = lessons.layer_table(config=ModelConfig())
    assert sum(r["params"] for r in rows) == 162918
    assert rows[1]["output"] == (576,)
    deconv = [r for r in rows if r["layer"].startswith("image_branch.deconv")]
    assert [r["input"][1:] for r in deconv] == [(17, 22), (32, 42), (68, 88)]
    assert rows[-1]["output"] == (3, 60, 80) and rows[-1]["activation"] == "ReLU"


def test_schedule_curves_follow_the_paper():
    c = lessons.schedule_curves()
    assert c["lr"][0] == pytest.approx(1e-3) and c["lr"][-1] == pytest.approx(1e-5)
    assert c["alpha"][0] == 0 and c["alpha"][-1] == 1
    half = np.searchsorted(c["iteration"], 25_000)
    assert np.all(c["alpha"][half:] == 1)


def _evaluation(pred, true):
    s = np.zeros(pred.shape, np.float32)
    from bodyimage_lite.metrics import appearance_match

    return lessons.LessonEvaluation(s, s, pred, true, s, mask_match(pred, true), appearance_match(s, s, pred, true), 0.1)


def test_where_masks_fail_puts_a_one_pixel_shift_on_the_edge():
    true = np.zeros((1, 20, 20), bool)
    true[0, 5:15, 5:15] = True
    pred = np.broadcast_to(np.roll(true, 1, axis=2)[..., None], (1, 20, 20, 3)).copy()
    f = lessons.where_masks_fail(_evaluation(pred, true), width=1)
    assert f["edge"] == pytest.approx(1.0) and f["world"] == 0 and f["body_interior"] == 0
    assert f["missed"] == f["extra"] == 30  # one column of 10 pixels x 3 channels each way


def test_where_masks_fail_sees_far_extras_in_the_world():
    true = np.zeros((1, 20, 20), bool)
    true[0, 2:6, 2:6] = True
    pred = np.zeros((1, 20, 20, 3), bool)
    pred[0, 2:6, 2:6] = True
    pred[0, 15, 15] = True
    f = lessons.where_masks_fail(_evaluation(pred, true))
    assert f["world"] == pytest.approx(1.0) and f["extra"] == 3


def test_fit_lesson_threshold_finds_a_known_body_mode():
    rng = np.random.default_rng(0)
    e = np.concatenate([rng.normal(0.03, 0.01, 20000), rng.normal(0.2, 0.06, 80000)]).clip(0)
    r = lessons.fit_lesson_threshold(e)
    assert r.body_mode_ok and 0.04 < r.threshold < 0.09


def test_comparison_table_puts_the_paper_beside_the_model():
    true = np.zeros((2, 4, 4), bool)
    true[0, :2] = True
    pred = np.broadcast_to(true[..., None], (2, 4, 4, 3)).copy()
    table = lessons.comparison_table(_evaluation(pred, true))
    assert "88.8 ± 13.3 %" in table and "100.0 ± 0.0 %" in table and "(1 of 2)" in table


def test_lesson_model_prefers_the_pretrained_model_and_its_threshold(tmp_path, small_dataset, ci_run, monkeypatch,
                                                                    capsys):
    import json
    import shutil

    from bodyimage_lite import evaluation

    trained = ci_run[1]
    shipped = tmp_path / "pretrained"
    shipped.mkdir()
    shutil.copy(trained.model_file, shipped / "model.pt")
    (shipped / "threshold.json").write_text(json.dumps({"threshold": 0.07, "method": "gmm"}))
    monkeypatch.setattr(evaluation, "PRETRAINED", shipped)
    capsys.readouterr()
    model, T, source = lessons.lesson_model(small_dataset, fast=True, run_dir=tmp_path / "unused")
    assert T == 0.07 and "pretrained" in source and "pretrained" in capsys.readouterr().out
    assert not (tmp_path / "unused").exists()  # nothing was trained
    (shipped / "threshold.json").unlink()  # no stored threshold: fitted from the training motor states
    _, T2, _ = lessons.lesson_model(small_dataset, fast=True)
    assert np.isfinite(T2) and T2 >= 0
    assert not (shipped / "lesson_threshold.json").exists()  # the shipped folder is never written to
