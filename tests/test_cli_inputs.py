"""Empty and degenerate inputs through every command of ``bodyimage``: zero postures, one sample, a data
set of one posture, NaN, extra columns. Each gets a message in the kit's words (exit code 2, one line,
no traceback) or a correct result (exit code 0)."""

from __future__ import annotations

import io
import json
import sys

import numpy as np
import pytest

from bodyimage_lite import cli, meshes
from bodyimage_lite.dataset import DatasetError, load_dataset, save_dataset


def _write(path, ds, motor, reps: int = 1):
    """A data set file of ``ds``'s first sample repeated ``reps`` times, with motor states ``motor``."""
    pick = np.zeros(reps, int) if len(motor) else np.zeros(0, int)
    arrays = {k: getattr(ds, k)[pick] for k in ("images", "clean", "coverage")}
    save_dataset({**arrays, "motor": motor, "meta": {**ds.meta, "n": len(motor)}}, path)
    return str(path)


@pytest.fixture(scope="module")
def sets(small_dataset, small_dataset_path, tmp_path_factory):
    """Degenerate data sets (made from the session's small one) and motor files, by name."""
    d = tmp_path_factory.mktemp("inputs")
    m = small_dataset.motor
    paths = {
        "small": str(small_dataset_path),
        "one": _write(d / "one.npz", small_dataset, m[:1]),
        "posture": _write(d / "posture.npz", small_dataset, np.repeat(m[:1], 12, 0), 12),  # one posture
        "nan": _write(d / "nan.npz", small_dataset, np.full((12, 4), np.nan), 12),
        "empty": _write(d / "empty.npz", small_dataset, m[:0], 0),
    }
    with np.load(paths["posture"]) as z:  # a fifth motor column
        arrays = {k: z[k] for k in z.files}
    arrays["motor"] = np.concatenate([arrays["motor"], np.zeros((12, 1))], 1)
    np.savez(d / "extra.npz", **arrays)
    paths["extra"] = str(d / "extra.npz")
    for name, motor in {
        "zero": np.zeros((0, 4)),
        "flat": m[0],
        "row": m[:1],
        "nanm": np.full((3, 4), np.nan),
        "wide": np.zeros((3, 5)),
    }.items():
        np.save(d / f"{name}.npy", motor)
        paths[name] = str(d / f"{name}.npy")
    paths["dir"] = d
    return paths


@pytest.fixture
def bodyimage(capsys):
    """Run ``bodyimage ARGS`` in-process: (exit code, stdout, stderr)."""

    def run(*argv):
        code = cli.main([str(a) for a in argv])
        out, err = capsys.readouterr()
        assert "Traceback" not in out + err
        return code, out, err

    return run


def refused(result, *words):
    """One message in the kit's words (one "error:", these words in it), with exit code 2."""
    code, _, err = result
    assert code == 2, err
    assert err.startswith("error:") and err.count("error:") == 1, err
    for w in words:
        assert w in err, err


def test_setup_pepper(bodyimage, monkeypatch):
    code, out, _ = bodyimage("setup-pepper")
    assert code == 0 and "already installed" in out
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    monkeypatch.delenv(meshes.ACCEPT_ENV, raising=False)
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # no terminal, no answer
    refused(bodyimage("setup-pepper"), "(command line: --accept-license)")


def test_gmm_components(bodyimage, sets):
    refused(bodyimage("gmm-components", "--data", sets["empty"]), "holds no samples")
    refused(bodyimage("gmm-components", "--data", sets["nan"]), "RShoulderPitch is NaN", "damaged")
    refused(bodyimage("gmm-components", "--data", sets["extra"]), "motor is float64(12, 5), expected")
    refused(bodyimage("gmm-components", "--data", sets["one"], "--k", "0"), "(command line: --k)")
    code, out, _ = bodyimage("gmm-components", "--data", sets["one"], "--k", "1", "2")
    assert code == 0 and "k = 1:" in out and "k = 2:" in out


def test_ceiling(bodyimage, sets):
    out = sets["dir"] / "ceiling"
    refused(bodyimage("ceiling", "--postures", 0, "--out", out, "--model="), "at least 1 posture")
    refused(
        bodyimage("ceiling", "--postures", 1, "--k", 1, "--out", out, "--model="), "at least 2 backgrounds"
    )
    code, said, _ = bodyimage("ceiling", "--postures", 1, "--k", 2, "--out", out, "--model=")
    assert code == 0 and "1 postures, 2 backgrounds" in said and (out / "ceiling.json").exists()


def test_decompose(bodyimage, sets):
    out = sets["dir"] / "decomposition"
    refused(bodyimage("decompose", "--postures", 0, "--out", out), "at least 1 posture")
    refused(bodyimage("decompose", "--postures", 1, "--k", 1, "--out", out), "at least 2 backgrounds")
    code, _, _ = bodyimage("decompose", "--postures", 1, "--k", 2, "--out", out)
    assert code == 0 and (out / "decomposition.json").exists()


def test_compare(bodyimage, sets):
    d = sets["dir"]
    refused(bodyimage("compare", d / "nothing"), "at least one candidate")
    refused(bodyimage("compare", d / "nothing", d / "nor"), "holds no evaluation")
    for name in ("e1", "e2"):  # evaluations of one sample each
        assert (
            bodyimage("evaluate", "--test", sets["one"], "--train", sets["small"], "--out", d / name)[0] == 0
        )
    refused(bodyimage("compare", d / "e1", d / "e2"), "scored on 1 sample", "needs at least 2")


def test_check_render(bodyimage):
    code, out, _ = bodyimage("check-render")
    assert code == 0 and out.strip()


def test_generate(bodyimage, sets, tmp_path):
    refused(bodyimage("generate", "--n", 0, "--out", tmp_path / "g.npz"), "(command line: --n)")
    (tmp_path / "file").write_text("")
    refused(
        bodyimage("generate", "--n", 1, "--out", tmp_path / "file" / "g.npz"), "cannot write the data set"
    )
    code, _, _ = bodyimage("generate", "--n", 1, "--workers", 1, "--out", tmp_path / "g.npz")
    assert code == 0 and len(load_dataset(tmp_path / "g.npz")) == 1


def test_generate_if_missing(bodyimage, tmp_path):
    """--if-missing (the Makefile's): makes a missing set, keeps the same set untouched, refuses another."""
    g = tmp_path / "g.npz"
    code, out, _ = bodyimage("generate", "--if-missing", "--n", 2, "--seed", 3, "--workers", 1, "--out", g)
    assert code == 0 and len(load_dataset(g)) == 2 and "using" in out
    made = g.stat().st_mtime_ns
    code, out, _ = bodyimage("generate", "--if-missing", "--n", 2, "--seed", 3, "--out", g)
    assert code == 0 and g.stat().st_mtime_ns == made and "the set asked for" in out
    refused(
        bodyimage("generate", "--if-missing", "--n", 2, "--seed", 4, "--out", g),
        "is not the data set asked for",
        "its seed is 3, not 4",
    )
    assert g.stat().st_mtime_ns == made and load_dataset(g).meta["seed"] == 3


def test_figure_data(bodyimage, sets, tmp_path):
    png = tmp_path / "f.png"
    refused(bodyimage("figure-data", "--data", sets["empty"], "--out", png), "holds no samples")
    refused(bodyimage("figure-data", "--data", sets["nan"], "--out", png), "is NaN")
    refused(
        bodyimage("figure-data", "--data", sets["one"], "--samples", 0, "--out", png),
        "(command line: --samples)",
    )
    refused(
        bodyimage("figure-data", "--data", sets["one"], "--samples", 6, "--out", png), "data set's 1; got 6"
    )
    assert (
        bodyimage("figure-data", "--data", sets["one"], "--samples", 1, "--out", png)[0] == 0 and png.exists()
    )


def test_figure_backgrounds(bodyimage, tmp_path):
    png = tmp_path / "b.png"
    refused(bodyimage("figure-backgrounds", "--n", 0, "--out", png), "(command line: --n)")
    assert bodyimage("figure-backgrounds", "--n", 1, "--out", png)[0] == 0 and png.exists()


def test_train(bodyimage, sets, tmp_path):
    ci = ("--profile", "ci")
    refused(bodyimage("train", "--data", sets["empty"], "--out", tmp_path / "a", *ci), "holds no samples")
    refused(bodyimage("train", "--data", sets["nan"], "--out", tmp_path / "a", *ci), "is NaN")
    refused(bodyimage("train", "--data", sets["extra"], "--out", tmp_path / "a", *ci), "(12, 5)")
    refused(
        bodyimage("train", "--data", sets["one"], "--samples", 0, "--out", tmp_path / "a", *ci),
        "(command line: --samples)",
    )
    for name in ("one", "posture"):  # one sample; many samples of one posture
        assert bodyimage("train", "--data", sets[name], "--out", tmp_path / name, *ci)[0] == 0
        assert (tmp_path / name / "model.pt").exists()


def test_train_if_unfinished(bodyimage, sets, tmp_path):
    """--if-unfinished (the Makefile's): continues a stopped run, keeps a finished one of the same settings,
    refuses a finished one of other settings; --resume with it is refused by the parser."""
    run, ci = tmp_path / "r", ("--data", sets["small"], "--profile", "ci")
    assert bodyimage("train", *ci, "--out", run, "--iterations", 10)[0] == 0  # a shorter run, finished
    refused(bodyimage("train", *ci, "--out", run, "--if-unfinished"), "other settings", "iterations")
    stopped = tmp_path / "s"
    assert bodyimage("train", *ci, "--out", stopped)[0] == 0
    (stopped / "model.pt").unlink()  # as if stopped after its last checkpoint
    code, out, _ = bodyimage("train", *ci, "--out", stopped, "--if-unfinished")
    assert code == 0 and "training" in out and (stopped / "model.pt").exists()
    assert "resumed" in json.loads((stopped / "environment.json").read_text())  # continued, not restarted
    made = (stopped / "model.pt").stat().st_mtime_ns
    code, out, _ = bodyimage("train", *ci, "--out", stopped, "--if-unfinished")
    assert code == 0 and "kept" in out and (stopped / "model.pt").stat().st_mtime_ns == made
    with pytest.raises(SystemExit) as stop:  # argparse's own refusal, its usage line on stderr
        bodyimage("train", *ci, "--out", stopped, "--if-unfinished", "--resume")
    assert stop.value.code == 2


def test_evaluate(bodyimage, sets, tmp_path):
    small = ("--train", sets["small"])
    refused(
        bodyimage("evaluate", "--test", sets["empty"], *small, "--out", tmp_path / "e"), "holds no samples"
    )
    refused(bodyimage("evaluate", "--test", sets["nan"], *small, "--out", tmp_path / "e"), "is NaN")
    for name in ("one", "posture"):
        code, _, _ = bodyimage("evaluate", "--test", sets[name], *small, "--out", tmp_path / name)
        metrics = json.loads((tmp_path / name / "metrics.json").read_text())
        assert code == 0 and metrics["mask_match"]["n"] == len(load_dataset(sets[name]))
        assert (tmp_path / name / "figures" / "fig6_evaluation.png").exists()


def test_predict(bodyimage, sets, tmp_path):
    out = tmp_path / "p.npz"
    refused(bodyimage("predict", "--motor", sets["zero"], "--out", out), "holds no postures", "--motor")
    refused(bodyimage("predict", "--motor", sets["flat"], "--out", out), "shape (N, 4)", "(4,)")
    refused(bodyimage("predict", "--motor", sets["wide"], "--out", out), "shape (N, 4)", "(3, 5)")
    refused(bodyimage("predict", "--motor", sets["nanm"], "--out", out), "nanm.npy: RShoulderPitch is NaN")
    refused(
        bodyimage("predict", "--motor", sets["row"], "--out", out, "--batch-size", 0),
        "(command line: --batch-size)",
    )
    assert not out.exists()
    assert bodyimage("predict", "--motor", sets["row"], "--out", out)[0] == 0
    with np.load(out) as z:
        assert z["s_hat"].shape == (1, 60, 80, 3) and np.isfinite(z["e_hat"]).all()


def test_reproduce(bodyimage, tmp_path):
    where = ("--data-dir", tmp_path / "data", "--runs-dir", tmp_path / "runs", "--profile", "ci")
    refused(bodyimage("reproduce", *where, "--n-train", 0), "(command line: --n-train)")
    refused(bodyimage("reproduce", *where, "--n-test", 0), "(command line: --n-test)")
    assert not (tmp_path / "data").exists()


def test_ablate(bodyimage, tmp_path, no_generation):
    where = ("--out", tmp_path / "a", "--data-dir", tmp_path / "d", "--only", "default", "--workers", 1)
    refused(bodyimage("ablate", *where, "--n-train", 0), "(command line: --n-train)")
    refused(bodyimage("ablate", *where, "--n-val", 0), "(command line: --n-val)")
    refused(bodyimage("ablate", *where, "--seeds", 0), "(command line: --seeds)")
    refused(bodyimage("ablate", *where, "--iterations", 0), "(command line: --iterations)")


def test_babbling(bodyimage, tmp_path, no_generation):
    where = ("--out", tmp_path / "b", "--data-dir", tmp_path / "d", "--dims", 4, "--workers", 1)
    refused(bodyimage("babbling", *where, "--sizes", 0), "(command line: --sizes)")
    refused(bodyimage("babbling", *where, "--sizes", 10, "--seeds", 0), "(command line: --seeds)")
    refused(bodyimage("babbling", *where, "--sizes", 10, "--n-test", 0), "(command line: --n-test)")
    refused(bodyimage("babbling", *where, "--sizes", 1, "--k", 1), "(command line: --k)")
    refused(bodyimage("babbling", *where, "--sizes", 10, "--iterations", 0), "(command line: --iterations)")


def test_time_to_quality(bodyimage, sets, tmp_path, monkeypatch):
    # the validation set is made if missing (500 samples): the session's small set stands in for it
    monkeypatch.setattr(cli, "ensure_dataset", lambda path, n, seed, **kw: load_dataset(path))
    where = ("--val", sets["small"], "--out", tmp_path / "t", "--only", "quick", "--workers", 1)
    refused(bodyimage("time-to-quality", "--data", sets["empty"], *where), "holds no samples")
    refused(bodyimage("time-to-quality", "--data", sets["nan"], *where), "is NaN")
    refused(
        bodyimage("time-to-quality", "--data", sets["one"], *where, "--points", 0), "(command line: --points)"
    )
    refused(
        bodyimage("time-to-quality", "--data", sets["one"], *where, "--images", 10, "--points", 4),
        "(command line: --images)",
    )


def test_time_to_quality_makes_the_kit_s_training_set_when_it_is_missing(
    bodyimage, sets, tmp_path, monkeypatch
):
    made = []

    def ensure(path, n, seed, **kw):
        made.append((n, seed))
        raise DatasetError("stopped here by the test")

    monkeypatch.setattr(cli, "ensure_dataset", ensure)
    missing = tmp_path / "train.npz"
    code, out, err = bodyimage(
        "time-to-quality", "--data", missing, "--val", sets["small"], "--out", tmp_path / "t"
    )
    assert code == 2 and "stopped here by the test" in err
    assert (
        made == [(8000, 0)]
        and f"{missing} is missing: generating the training set (8000 samples, seed 0)" in out
    )


def test_the_experiments_commands_default_to_the_experiments_base_profile():
    """`train` and `reproduce` take the quick profile; the error-branch probe, whose documented runs are
    the paper's network's, takes quick32 (config.PROFILES), so a new quick profile does not change them."""
    parser = cli.build_parser()
    assert parser.parse_args(["train", "--out", "r"]).profile == "quick"
    assert parser.parse_args(["reproduce"]).profile == "quick"
    assert parser.parse_args(["error-branch"]).profile == "quick32"


def test_time_to_quality_figure(bodyimage, tmp_path):
    refused(
        bodyimage("time-to-quality-figure", tmp_path / "none.json", "--out", tmp_path / "f.png"),
        "does not exist",
    )
    sweep = {"images": 100, "points": 1, "curves": {}}
    (tmp_path / "t.json").write_text(json.dumps(sweep))
    refused(
        bodyimage(
            "time-to-quality-figure", tmp_path / "t.json", "--curves", "quick", "--out", tmp_path / "f.png"
        ),
        "(command line: --curves)",
    )
    assert not (tmp_path / "f.png").exists()
