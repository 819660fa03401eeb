"""Sweeps on both engines: real data, real (tiny) training, a real Ray head on 127.0.0.1."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from bodyimage_lite import cli
from bodyimage_lite.config import SettingError
from bodyimage_lite.dataset import DatasetError
from bodyimage_lite.experiments.sweep import DataSpec, RunSpec, run_sweep, seed_cell, seed_summary
from bodyimage_lite.runs import RunLockedError, run_lock
from bodyimage_lite.training import train

TINY = {"profile": "ci", "iterations": 20, "checkpoint_every": 10}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """A 24-sample training set (seed 0) and a 12-sample validation set (seed 2), made once."""
    d = tmp_path_factory.mktemp("sweep_data")
    train_spec, val_spec = DataSpec(str(d / "train.npz"), 24, 0), DataSpec(str(d / "val.npz"), 12, 2)
    train_spec.ensure(2), val_spec.ensure(2)
    return train_spec, val_spec


def specs(out: Path, data, seeds=(0, 1), **settings) -> list[RunSpec]:
    return [RunSpec("tiny", s, str(out / f"seed{s}"), *data, {**TINY, **settings}) for s in seeds]


def comparable(r: dict) -> dict:
    """A result without what differs between two copies of the same run (its folder, its time)."""
    return {k: v for k, v in r.items() if k not in ("folder", "minutes")}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head(tmp_path_factory):
    """A Ray head on 127.0.0.1 with 2 CPUs, in its own process (``ray start --block``); stopped after."""
    pytest.importorskip("ray", reason="Ray is not installed: python kit.py setup --with-ray")
    port = _free_port()
    ray_cli = Path(sys.executable).with_name("ray")
    # Ray's token authentication: the head and this test (the driver) share a fresh token.
    token = {"RAY_AUTH_TOKEN": secrets.token_hex(16), "RAY_USAGE_STATS_ENABLED": "0"}
    before = {k: os.environ.get(k) for k in token}
    os.environ.update(token)
    env = dict(os.environ)
    head = subprocess.Popen(
        [ray_cli, "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port)]
        + ["--num-cpus", "2", "--include-dashboard", "false", "--object-store-memory", str(100 * 2**20)]
        + ["--temp-dir", str(tmp_path_factory.mktemp("ray"))],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    address = f"127.0.0.1:{port}"
    for _ in range(120):  # the head is up once its port answers
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        if head.poll() is not None:
            pytest.fail(f"ray start exited with {head.returncode}")
        time.sleep(0.5)
    time.sleep(2)
    yield address
    for k, v in before.items():
        if v is None:
            os.environ.pop(k)
        else:
            os.environ[k] = v
    os.killpg(head.pid, signal.SIGTERM)  # the head's whole process group: raylet, GCS, workers
    with contextlib.suppress(subprocess.TimeoutExpired):
        head.wait(15)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(head.pid, signal.SIGKILL)


def test_local_engine_runs_a_sweep_and_does_not_redo_a_finished_run(data, tmp_path):
    results = run_sweep(specs(tmp_path, data), engine="local", workers=2, progress=False)
    assert [(r["name"], r["seed"]) for r in results] == [("tiny", 0), ("tiny", 1)]
    # two seeds: two different runs (their losses differ), each scored on the validation set
    assert results[0]["last_losses"]["loss"] != results[1]["last_losses"]["loss"]
    assert all(r["scored_on"]["seed"] == 2 and r["iterations"] == 20 for r in results)
    for s in (0, 1):
        assert (tmp_path / f"seed{s}" / "result.json").exists() and (
            tmp_path / f"seed{s}" / "run.log"
        ).exists()
        assert "tiny, seed" in (tmp_path / f"seed{s}" / "run.log").read_text()
    stamp = (tmp_path / "seed0" / "model.pt").stat().st_mtime_ns
    again = run_sweep(specs(tmp_path, data), engine="local", workers=2, progress=False)
    assert again == results and (tmp_path / "seed0" / "model.pt").stat().st_mtime_ns == stamp


def test_ray_gives_the_local_engines_results(data, tmp_path, ray_head):
    local = run_sweep(specs(tmp_path / "local", data), engine="local", workers=2, progress=False)
    on_ray = run_sweep(specs(tmp_path / "ray", data), engine="ray", address=ray_head, progress=False)
    assert [comparable(r) for r in on_ray] == [comparable(r) for r in local]
    assert all("error" not in r for r in on_ray)


def test_a_killed_run_resumes_from_its_checkpoint(data, tmp_path, capsys):
    whole = run_sweep(specs(tmp_path / "whole", data, seeds=(0,)), workers=1, progress=False)[0]
    # A worker killed after 10 of 20 iterations: its checkpoint, and a lock naming a process that is gone.
    spec = specs(tmp_path / "killed", data, seeds=(0,))[0]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as a sweep's worker trains: the same arithmetic, the same weights
    try:
        train(spec.train.ensure(1), spec.folder, spec.config(), progress=False, until=10)
    finally:
        torch.set_num_threads(threads)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock = {"pid": dead.pid, "host": socket.gethostname(), "started": "earlier", "command": "a killed sweep"}
    (Path(spec.folder) / ".lock").write_text(json.dumps(lock))
    resumed = run_sweep([spec], workers=1, progress=False)[0]
    assert comparable(resumed) == comparable(whole)
    log = (Path(spec.folder) / "run.log").read_text()
    assert "which is gone; taking it over" in log and not (Path(spec.folder) / ".lock").exists()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_worker_does_not_outlive_its_sweep(data, tmp_path):
    """A sweep killed alone (SIGKILL, or a SIGTERM it does not catch) takes its workers with it."""
    spec = specs(tmp_path, data, seeds=(0,), iterations=10**7, checkpoint_every=10**6)[0]
    code = (
        "from bodyimage_lite.experiments.sweep import RunSpec, DataSpec, run_sweep\n"
        f"spec = {spec!r}\n"
        "run_sweep([spec], workers=1, progress=False)\n"
    )
    sweep = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    log = Path(spec.folder) / "run.log"
    try:
        for _ in range(240):  # the worker names its pid in the run's log once it starts
            if log.exists() and "(pid " in log.read_text():
                break
            time.sleep(0.25)
        else:
            pytest.fail("the sweep's worker did not start within a minute")
        worker = int(log.read_text().split("(pid ")[1].split(",")[0])
        assert _alive(worker)
        sweep.kill()  # the sweep alone, not its process group
        sweep.wait()
        for _ in range(40):
            if not _alive(worker):
                break
            time.sleep(0.25)
        else:
            pytest.fail("the sweep's worker went on training after the sweep was killed")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(sweep.pid, signal.SIGKILL)  # whatever is left of it, the worker included


def test_a_failing_run_is_reported_and_the_others_go_on(data, tmp_path, capsys):
    good = specs(tmp_path, data, seeds=(0,))
    bad = [RunSpec("broken", 0, str(tmp_path / "broken"), *data, {**TINY, "init": "nonsense"})]
    results = run_sweep(bad + good, engine="local", workers=2, progress=True)
    assert "error" in results[0] and "nonsense" in results[0]["error"]
    assert "Traceback" in Path(results[0]["log"]).read_text()
    assert "error" not in results[1] and (tmp_path / "seed0" / "result.json").exists()
    out = capsys.readouterr()
    assert "failed: broken, seed 0" in out.err + out.out and "1 of 2 runs failed" in out.out
    assert not (tmp_path / "broken" / "result.json").exists()  # tried again next time


def test_sweeps_refuse_what_they_cannot_do(data, tmp_path):
    with pytest.raises(SettingError, match="choose one of local, ray"):
        run_sweep(specs(tmp_path, data), engine="slurm")
    with pytest.raises(SettingError, match="use it with --engine ray"):
        run_sweep(specs(tmp_path, data), address="auto")
    twice = specs(tmp_path, data, seeds=(0,)) * 2
    with pytest.raises(SettingError, match="share a folder"):
        run_sweep(twice)
    run_sweep(specs(tmp_path, data, seeds=(0,)), workers=1, progress=False)
    other = specs(tmp_path, data, seeds=(0,), iterations=30)
    (tmp_path / "seed0" / "result.json").unlink()
    with pytest.raises(SettingError, match=r"holds a run with other settings \(iterations\)"):
        run_sweep(other, workers=1, progress=False)  # refused before anything runs


def missing_data(tmp_path, **settings) -> list[RunSpec]:
    """A run whose data sets are not made yet (a sweep would make them first)."""
    data = (
        DataSpec(str(tmp_path / "d" / "train.npz"), 24, 0),
        DataSpec(str(tmp_path / "d" / "val.npz"), 12, 2),
    )
    return [RunSpec("tiny", 0, str(tmp_path / "run"), *data, {**TINY, **settings})]


def test_a_cluster_that_is_not_there_is_refused_before_any_data_is_made(tmp_path, no_generation, capsys):
    address = f"127.0.0.1:{_free_port()}"  # nothing listens there
    with pytest.raises(SettingError, match=f"nothing answers at {address}") as e:
        run_sweep(missing_data(tmp_path), engine="ray", address=address, progress=False)
    assert e.value.setting == "address"
    flags = ["--engine", "ray", "--address", address, "--workers", "1"]
    ablate = ["ablate", "--out", str(tmp_path / "a"), "--data-dir", str(tmp_path / "ad"), "--only", "default"]
    babbling = ["babbling", "--out", str(tmp_path / "b"), "--data-dir", str(tmp_path / "bd"), "--sizes", "10"]
    ttq = ["time-to-quality", "--out", str(tmp_path / "t"), "--val", str(tmp_path / "val.npz")]
    for argv in (ablate, babbling, ttq):
        assert cli.main(argv + flags) == 2, argv[0]
        err = capsys.readouterr().err
        assert f"nothing answers at {address}" in err and "(command line: --address)" in err, argv[0]


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="Ray is installed here")
def test_ray_not_installed_is_said_before_any_data_is_made(tmp_path, no_generation):
    with socket.socket() as listening:  # something answers at the address; Ray is what is missing
        listening.bind(("127.0.0.1", 0))
        listening.listen()
        address = f"127.0.0.1:{listening.getsockname()[1]}"
        with pytest.raises(SettingError, match="needs Ray, which is not installed"):
            run_sweep(missing_data(tmp_path), engine="ray", address=address, progress=False)


def test_a_run_folder_being_trained_into_is_refused_before_any_data_is_made(tmp_path, no_generation):
    spec = missing_data(tmp_path)
    with run_lock(spec[0].folder), pytest.raises(RunLockedError, match=f"process {os.getpid()}"):
        run_sweep(spec, workers=1, progress=False)


def test_data_and_settings_are_checked_before_any_data_is_made(tmp_path, no_generation):
    spec = missing_data(tmp_path)
    Path(spec[0].score_on.path).parent.mkdir(parents=True)
    Path(spec[0].score_on.path).write_bytes(b"not a data set")  # the second set: the first is to make
    with pytest.raises(DatasetError, match=r"val\.npz is not the data set asked for"):
        run_sweep(spec, workers=1, progress=False)
    (tmp_path / "file").write_text("")
    under_a_file = DataSpec(str(tmp_path / "file" / "train.npz"), 24, 0)
    spec = [RunSpec("tiny", 0, str(tmp_path / "run"), under_a_file, under_a_file, TINY)]
    with pytest.raises(SettingError, match="cannot write the data set"):
        run_sweep(spec, workers=1, progress=False)
    with pytest.raises(SettingError, match="iterations must be at least 1"):
        run_sweep(missing_data(tmp_path / "zero", iterations=0), workers=1, progress=False)
    with pytest.raises(no_generation):  # with nothing wrong, generating is what comes next
        run_sweep(missing_data(tmp_path / "fine"), workers=1, progress=False)


def test_seed_summaries_say_how_many_seeds_are_in():
    s = seed_summary([0.70, 0.74, None], asked=3)
    assert s["n"] == 2 and not s["complete"] and s["mean"] == pytest.approx(0.72)
    assert s["spread"] == pytest.approx(0.028284, abs=1e-6)
    assert seed_cell(s) == "72.0 ± 2.8 % (n = 2 of 3)"
    assert seed_cell(seed_summary([0.5], asked=1)) == "50.0 % (n = 1)"
    assert seed_cell(seed_summary([], asked=2)) == "none of 2"
