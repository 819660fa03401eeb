import json

import numpy as np
import pytest
import torch

from bodyimage_lite.config import SettingError, profile
from bodyimage_lite.losses import paper_losses
from bodyimage_lite.schedules import alpha_at, lr_at, schedule_curves
from bodyimage_lite.training import train


def test_schedules_are_the_papers():
    cfg = profile("paper")
    assert lr_at(cfg, 0) == pytest.approx(1e-3) and lr_at(cfg, cfg.iterations - 1) == pytest.approx(1e-5)
    assert lr_at(cfg, (cfg.iterations - 1) // 2) == pytest.approx((1e-3 + 1e-5) / 2, rel=1e-3)
    assert alpha_at(cfg, 0) == 0 and alpha_at(cfg, 12_500) == pytest.approx(0.5)
    assert alpha_at(cfg, 25_000) == 1 and alpha_at(cfg, 40_000) == 1


def test_error_target_reaches_the_image_branch_unless_detached():
    from bodyimage_lite.model import BodyImageNet, ModelConfig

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
    rows = np.loadtxt(run / "losses.csv", delimiter=",", skiprows=1)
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
    with pytest.raises(ValueError, match="settings differ"):
        train(small_dataset, tmp_path / "split", profile("ci", batch_size=3), resume=True, progress=False)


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
    from bodyimage_lite import training
    from bodyimage_lite.model import BodyImageNet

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
