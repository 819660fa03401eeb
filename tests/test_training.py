import json
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from bodyimage_lite import inference, runs, training
from bodyimage_lite.config import SettingError, profile
from bodyimage_lite.devices import micro_batch_candidates, prepare_model, resolve_micro_batch
from bodyimage_lite.losses import paper_losses
from bodyimage_lite.model import BodyImageNet, ModelConfig
from bodyimage_lite.runs import ModelFileError, read_losses
from bodyimage_lite.schedules import alpha_at, lr_at, schedule_curves
from bodyimage_lite.training import measure_speed, train, training_step


def test_schedules_are_the_papers():
    cfg = profile("paper")
    assert lr_at(cfg, 0) == pytest.approx(1e-3) and lr_at(cfg, cfg.iterations - 1) == pytest.approx(1e-5)
    assert lr_at(cfg, (cfg.iterations - 1) // 2) == pytest.approx((1e-3 + 1e-5) / 2, rel=1e-3)
    assert alpha_at(cfg, 0) == 0 and alpha_at(cfg, 12_500) == pytest.approx(0.5)
    assert alpha_at(cfg, 25_000) == 1 and alpha_at(cfg, 40_000) == 1


def test_error_target_reaches_the_image_branch_unless_detached():
    torch.manual_seed(0)
    net = BodyImageNet(ModelConfig(filters=8))
    m, x = torch.rand(4, 4) * 2 - 1, torch.rand(4, 3, 60, 80)
    grads = {}
    for detach in (False, True):
        net.zero_grad()
        s_hat, e_hat = net(m)
        _, l_err = paper_losses(s_hat, e_hat, x, detach_error_target=detach)
        l_err.backward()
        w = net.image_branch.convs[2].weight.grad
        grads[detach] = 0.0 if w is None else float(w.abs().sum())
    assert grads[False] > 0 and grads[True] == 0


def test_micro_batches_are_chosen_for_the_machine():
    cpu, gpu = torch.device("cpu"), torch.device("cuda")
    assert resolve_micro_batch(0, 32, cpu, "fp32") == 16  # 2 x 16
    assert resolve_micro_batch(0, 100, cpu, "fp32") == 15  # 6 x 15 + 10
    assert resolve_micro_batch(0, 8, cpu, "fp32") == 8
    assert resolve_micro_batch(0, 26, cpu, "fp32") == 13
    assert resolve_micro_batch(0, 100, cpu, "bf16") == 100  # AMX: the whole batch measured fastest
    assert resolve_micro_batch(0, 100, gpu, "bf16") == 100
    assert resolve_micro_batch(10, 32, cpu, "bf16") == 10 and resolve_micro_batch(64, 32, cpu, "fp32") == 32
    with pytest.raises(SettingError, match="micro_batch must be 0"):
        resolve_micro_batch(-1, 32, cpu, "fp32")


def _steps(micro_batch: int, n_steps: int = 4):
    """Losses and final weights of a few fp32 training steps on fixed batches of 12."""
    torch.manual_seed(0)
    cpu = torch.device("cpu")
    net = prepare_model(BodyImageNet(ModelConfig(filters=8)), cpu)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    gen = torch.Generator().manual_seed(1)
    losses = []
    for _ in range(n_steps):
        m = torch.rand(12, 4, generator=gen) * 2 - 1
        x = torch.rand(12, 3, 60, 80, generator=gen).contiguous(memory_format=torch.channels_last)
        losses.append(
            [t.item() for t in training_step(net, opt, m, x, 0.5, paper_losses, cpu, "fp32", micro_batch)]
        )
    return np.array(losses), torch.cat([p.detach().flatten() for p in net.parameters()])


def test_micro_batches_give_the_whole_batchs_step_up_to_rounding():
    whole, w_whole = _steps(12)
    for micro in (5, 4):  # 5 + 5 + 2 (unequal chunks), 3 x 4
        split, w_split = _steps(micro)
        np.testing.assert_allclose(split, whole, rtol=1e-5)
        # Adam divides by the gradient's size, so rounding in a near-zero gradient can move a weight
        # by a little of one step (LR 1e-3): allow 5 % of one
        assert float((w_split - w_whole).abs().max()) < 0.05 * 1e-3
    assert not np.allclose(_steps(12, 5)[0][-1], whole[-1])  # a different step would be told apart


def test_ci_profile_trains_and_writes_a_complete_run(small_dataset, tmp_path):
    cfg = profile("ci")
    result = train(small_dataset, tmp_path / "run", cfg, progress=False)
    run = tmp_path / "run"
    assert result.finished and result.model_file == run / "model.pt" and result.iteration == cfg.iterations
    for name in ("config.json", "environment.json", "losses.csv", "checkpoint.pt", "figures/loss_curves.png"):
        assert (run / name).exists(), name
    assert list((run / "figures").glob("progress_*.png"))
    env = json.loads((run / "environment.json").read_text())
    assert env["device"] == "cpu" and env["precision"] in ("bf16", "fp32")
    assert env["micro_batch"] == (cfg.batch_size if env["precision"] == "bf16" else 8)  # 8 images: one chunk
    assert env["cpu"]["model"] and isinstance(env["cpu"]["features"], list)  # which CPU a speed came from
    rows = read_losses(run)
    assert rows[-1, 0] == cfg.iterations and np.isfinite(rows).all()
    with pytest.raises(ValueError, match="already holds a run"):
        train(small_dataset, run, cfg, progress=False)


def test_resume_gives_the_weights_of_an_uninterrupted_run(small_dataset, tmp_path):
    cfg = profile("ci", checkpoint_every=7)
    whole = train(small_dataset, tmp_path / "whole", cfg, progress=False)
    stopped = train(small_dataset, tmp_path / "split", cfg, progress=False, until=13)
    assert not stopped.finished and stopped.iteration == 13 and not stopped.model_file.exists()
    assert torch.load(tmp_path / "split" / "checkpoint.pt", weights_only=True)["iteration"] == 13
    resumed = train(small_dataset, tmp_path / "split", cfg, resume=True, progress=False)
    a = torch.load(whole.model_file, weights_only=True)["state_dict"]
    b = torch.load(resumed.model_file, weights_only=True)["state_dict"]
    for k in a:
        assert torch.equal(a[k], b[k]), k
    env = json.loads((tmp_path / "split" / "environment.json").read_text())
    assert "resumed" not in json.loads((tmp_path / "whole" / "environment.json").read_text())
    assert [r["at_iteration"] for r in env["resumed"]] == [13] and env["resumed"][0]["cpu"] == env["cpu"]
    with pytest.raises(ValueError, match="settings differ"):
        train(small_dataset, tmp_path / "split", profile("ci", batch_size=3), resume=True, progress=False)
    # resuming a finished run is refused and leaves its records as they were
    before = {
        f: (tmp_path / "split" / f).read_bytes() for f in ("config.json", "environment.json", "model.pt")
    }
    with pytest.raises(SettingError, match="finished run"):
        train(small_dataset, tmp_path / "split", cfg, resume=True, progress=False)
    assert before == {f: (tmp_path / "split" / f).read_bytes() for f in before}


def test_bad_settings(small_dataset, tmp_path):
    with pytest.raises(ValueError, match="multiple of 4"):
        train(small_dataset, tmp_path / "r", profile("ci", filters=6), progress=False)
    with pytest.raises(ValueError, match="no CUDA" if not torch.cuda.is_available() else "never"):
        train(small_dataset, tmp_path / "r2", profile("ci", device="cuda"), progress=False)
    with pytest.raises(SettingError, match="resuming needs") as err:
        train(small_dataset, tmp_path / "r3", profile("ci"), resume=True, progress=False)
    assert err.value.setting == "resume" and "--" not in str(err.value)  # library words, not flags


def test_a_dead_error_branch_stops_the_run_with_advice(small_dataset, tmp_path, monkeypatch):
    """If the error branch's final ReLU dies (e_hat == 0 everywhere), training says so and stops."""

    class DeadOnArrival(BodyImageNet):
        def __init__(self, config):
            super().__init__(config)
            with torch.no_grad():
                self.error_branch.convs[2].bias.fill_(-100.0)

    monkeypatch.setattr(training, "BodyImageNet", DeadOnArrival)
    cfg = profile("ci", iterations=400, batch_size=2, filters=4, checkpoint_every=1000)
    with pytest.raises(training.DeadErrorBranchError, match="lower lr_start"):
        train(small_dataset, tmp_path / "dead", cfg, progress=False)
    assert (tmp_path / "dead" / "checkpoint.pt").exists()


def test_a_frozen_error_branch_stops_the_run_with_advice(small_dataset, tmp_path, monkeypatch):
    """An error branch whose ê is the same for every posture (not 0: L_err does not show it) is dead too."""

    class Frozen(BodyImageNet):  # ê averaged over the batch: above 0, but one ê for every posture
        def forward(self, m):
            s_hat, e_hat = super().forward(m)
            return s_hat, e_hat.mean(0, keepdim=True).expand_as(e_hat) + 0.01

    monkeypatch.setattr(training, "BodyImageNet", Frozen)
    cfg = profile("ci", iterations=400, batch_size=2, filters=4, checkpoint_every=1000)
    with pytest.raises(training.DeadErrorBranchError, match=r"froze near iteration 100: .* same error"):
        train(small_dataset, tmp_path / "frozen", cfg, progress=False)
    assert (tmp_path / "frozen" / "checkpoint.pt").exists()
    assert read_losses(tmp_path / "frozen")[-1][0] == 100 * training.FROZEN_CHECKS  # stopped at the 3rd check
    # the rule's measure: the spread across postures, 0 for identical ones, the std for two
    assert training.error_spread(torch.ones(4, 3, 2, 2)) == 0.0
    assert training.error_spread(torch.tensor([0.0, 2.0]).reshape(2, 1, 1, 1)) == pytest.approx(2**0.5)


def test_schedule_curves_follow_the_paper():
    c = schedule_curves()
    assert c["lr"][0] == pytest.approx(1e-3) and c["lr"][-1] == pytest.approx(1e-5)
    assert c["alpha"][0] == 0 and c["alpha"][-1] == 1
    half = np.searchsorted(c["iteration"], 25_000)
    assert np.all(c["alpha"][half:] == 1)


def test_a_custom_loss_function_is_what_training_minimises(small_dataset, tmp_path):
    """Lesson 03 trains with the student's loss: the loop must call it, not the kit's."""
    calls = []

    def loss_fn(s_hat, e_hat, s):
        calls.append(s_hat.shape)
        return paper_losses(s_hat, e_hat, s)

    cfg = profile("ci", iterations=5)
    assert train(small_dataset, tmp_path / "run", cfg, progress=False, loss_fn=loss_fn).finished
    assert len(calls) == 5 and calls[0][0] == cfg.batch_size


def test_ctrl_c_saves_a_checkpoint_and_reraises(small_dataset, tmp_path):
    def interrupt(s_hat, e_hat, s):
        if interrupt.calls == 3:
            raise KeyboardInterrupt
        interrupt.calls += 1
        return paper_losses(s_hat, e_hat, s)

    interrupt.calls = 0
    with pytest.raises(KeyboardInterrupt):
        train(small_dataset, tmp_path / "run", profile("ci"), progress=False, loss_fn=interrupt)
    assert torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)["iteration"] == 3
    assert not list((tmp_path / "run").glob(".*partial*"))


def test_a_run_can_start_from_a_trained_models_weights(small_dataset, tmp_path):
    first = train(small_dataset, tmp_path / "first", profile("ci"), progress=False)
    # LR 0 throughout: the second run's weights are the first run's, not a fresh initialisation
    still = profile("ci", lr_start=0.0, lr_end=0.0, seed=5, start_from=str(tmp_path / "first"))
    second = train(small_dataset, tmp_path / "second", still, progress=False)
    a = torch.load(first.model_file, weights_only=True)["state_dict"]
    b = torch.load(second.model_file, weights_only=True)["state_dict"]
    for k in a:
        assert torch.equal(a[k], b[k]), k
    recorded = json.loads((tmp_path / "second" / "config.json").read_text())["train"]["start_from"]
    assert recorded == str(tmp_path / "first")
    other = profile("ci", filters=4, start_from=str(tmp_path / "first"))
    with pytest.raises(SettingError, match="differs from this run's") as err:
        train(small_dataset, tmp_path / "third", other, progress=False)
    assert err.value.setting == "start_from" and not (tmp_path / "third" / "config.json").exists()
    with pytest.raises(SettingError, match="no model at"):
        train(small_dataset, tmp_path / "fourth", profile("ci", start_from=str(tmp_path)), progress=False)


def test_measure_speed_times_the_training_step_and_leaves_the_random_state(small_dataset):
    torch.manual_seed(5)
    before = torch.get_rng_state()
    rate = measure_speed(small_dataset, profile("ci"), seconds=0.5)
    assert torch.equal(torch.get_rng_state(), before)
    assert 5 < rate < 1e5  # images/s of 8-filter networks at batch 8 on any CPU


def test_one_chunk_is_the_plain_step_bit_for_bit():
    cpu = torch.device("cpu")
    weights = []
    for kit in (True, False):
        torch.manual_seed(0)
        net = prepare_model(BodyImageNet(ModelConfig(filters=8)), cpu)
        opt = torch.optim.Adam(net.parameters(), 1e-3)
        gen = torch.Generator().manual_seed(1)
        for _ in range(3):
            m = torch.rand(6, 4, generator=gen) * 2 - 1
            x = torch.rand(6, 3, 60, 80, generator=gen).contiguous(memory_format=torch.channels_last)
            if kit:
                training_step(net, opt, m, x, 0.3, paper_losses, cpu, "fp32", 6)
            else:  # the step as written before micro-batches
                l_rec, l_err = paper_losses(*net(m), x)
                opt.zero_grad(set_to_none=True)
                (l_rec + 0.3 * l_err).backward()
                opt.step()
        weights.append([p.detach().clone() for p in net.parameters()])
    assert all(torch.equal(a, b) for a, b in zip(*weights))


def test_a_second_trainer_into_a_locked_folder_is_refused_and_a_killed_ones_lock_is_stale(
    small_dataset, small_dataset_path, tmp_path, capsys
):
    run = tmp_path / "run"
    first = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bodyimage_lite.cli",
            "train",
            "--data",
            str(small_dataset_path),
            "--out",
            str(run),
        ]
        + ["--profile", "ci", "--iterations", "100000", "--checkpoint-every", "100000"],
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 90
        while not (run / ".lock").exists() and time.monotonic() < deadline and first.poll() is None:
            time.sleep(0.2)
        assert (run / ".lock").exists(), "the first trainer never took the lock"
        with pytest.raises(SettingError) as refused:
            train(small_dataset, run, profile("ci"), progress=False)
        said = str(refused.value)
        assert f"being trained into by process {first.pid} on {socket.gethostname()} since " in said
        assert "train into another folder" in said and refused.value.setting == "out"
    finally:
        first.kill()
        first.wait()
    assert (run / ".lock").exists()  # a killed process cannot clean up
    result = train(small_dataset, run, profile("ci"), progress=False)
    assert result.finished and not (run / ".lock").exists()
    assert f"was left by process {first.pid}, which is gone; taking it over" in capsys.readouterr().out


def test_the_lock_works_without_hard_links(small_dataset, tmp_path, monkeypatch):
    def no_links(src, dst):
        raise PermissionError("this file system has no hard links")

    monkeypatch.setattr(os, "link", no_links)
    with runs.run_lock(tmp_path / "run") as lock:
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        with pytest.raises(SettingError, match=f"being trained into by process {os.getpid()}"):
            train(small_dataset, tmp_path / "run", profile("ci"), progress=False)
    assert not lock.exists()


def test_run_errors_reads_a_run_half_way_and_at_the_end(tmp_path, small_dataset):
    cfg = profile("ci", iterations=20, checkpoint_every=10)
    run = tmp_path / "run"
    motor = small_dataset.motor[:5]
    with pytest.raises(ModelFileError, match=r"neither checkpoint.pt nor model.pt"):
        inference.run_errors(run, motor)
    half = training.train(small_dataset, run, cfg, until=10, progress=False)
    assert not half.finished and half.iteration == 10
    e_half = inference.run_errors(run, motor)
    assert e_half.shape == (5, *small_dataset.size, 3) and e_half.dtype == np.float32 and (e_half >= 0).all()
    done = training.train(small_dataset, run, cfg, resume=True, progress=False)
    assert done.finished
    model, _ = runs.load_model(done.model_file)
    assert np.allclose(inference.run_errors(run, motor), inference.predict(model, motor)[1], atol=1e-6)
    assert not np.allclose(e_half, inference.predict(model, motor)[1])  # 10 more iterations changed it


def test_micro_batch_candidates_are_near_equal_chunkings_and_the_whole_batch():
    cpu = torch.device("cpu")
    assert micro_batch_candidates(32, cpu, "fp32") == [8, 16, 32]  # 4 x 8, 2 x 16, 1 x 32 (<= 32 and 64)
    assert micro_batch_candidates(100, cpu, "fp32") == [8, 15, 25, 50, 100]  # 13, 7, 4 and 2 chunks, or 1
    assert micro_batch_candidates(8, cpu, "fp32") == [8]
    assert micro_batch_candidates(100, cpu, "bf16") == [100]
    assert micro_batch_candidates(32, torch.device("cuda"), "fp32") == [32]


def _refuse_to_measure(*args, **kwargs):
    raise AssertionError("the micro-batch was measured, where the run should have reused or ruled it")


def test_a_long_run_measures_its_micro_batch_and_a_resume_keeps_it(small_dataset, tmp_path, monkeypatch):
    monkeypatch.setattr(
        training, "MEASURE_MICRO_BATCH_FROM", 30
    )  # the ci profile's 30 iterations count as long
    cfg = profile("ci", batch_size=32, device="cpu", precision="fp32")
    train(small_dataset, tmp_path / "measured", cfg, progress=False, until=20)
    env = json.loads((tmp_path / "measured" / "environment.json").read_text())
    rates = {int(k): v for k, v in env["micro_batch_rates"].items()}
    assert sorted(rates) == [8, 16, 32] and all(r > 0 for r in rates.values())
    assert env["micro_batch"] == max(rates, key=rates.get)

    # resumed, it keeps the first sitting's choice untimed: another chunking would change the rounding
    monkeypatch.setattr(training, "choose_micro_batch", _refuse_to_measure)
    train(small_dataset, tmp_path / "measured", cfg, resume=True, progress=False)
    env = json.loads((tmp_path / "measured" / "environment.json").read_text())
    assert env["resumed"][-1]["micro_batch"] == env["micro_batch"]
    assert "micro_batch_rates" not in env["resumed"][-1]

    # timing the candidates on a throwaway network leaves the run as it would be with that chunking set
    chosen = profile("ci", batch_size=32, device="cpu", precision="fp32", micro_batch=env["micro_batch"])
    train(small_dataset, tmp_path / "set", chosen, progress=False)
    assert np.array_equal(read_losses(tmp_path / "measured"), read_losses(tmp_path / "set"))


def test_a_short_run_takes_the_rule_untimed(small_dataset, tmp_path, monkeypatch):
    monkeypatch.setattr(training, "choose_micro_batch", _refuse_to_measure)
    train(
        small_dataset, tmp_path, profile("ci", batch_size=32, device="cpu", precision="fp32"), progress=False
    )
    env = json.loads((tmp_path / "environment.json").read_text())
    assert env["micro_batch"] == 16 and "micro_batch_rates" not in env
