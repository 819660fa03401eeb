import json

import numpy as np
import pytest
import torch

from bodyimage_lite.config import profile
from bodyimage_lite.training import alpha_at, losses, lr_at, train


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
        _, _, l_err = losses(net, m, x, alpha=1.0, detach_error_target=detach)
        l_err.backward()
        w = net.image_branch.convs[2].weight.grad
        grads[detach] = 0.0 if w is None else float(w.abs().sum())
    assert grads[False] > 0 and grads[True] == 0


def test_ci_profile_trains_and_writes_a_complete_run(small_dataset, tmp_path):
    cfg = profile("ci")
    path = train(small_dataset, tmp_path / "run", cfg, progress=False)
    run = tmp_path / "run"
    assert path == run / "model.pt"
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
    stopped = train(small_dataset, tmp_path / "split", cfg, progress=False, stop_after=13)
    assert stopped.name == "checkpoint.pt"
    assert torch.load(stopped, weights_only=True)["iteration"] == 13
    resumed = train(small_dataset, tmp_path / "split", cfg, resume=True, progress=False)
    a = torch.load(whole, weights_only=True)["state_dict"]
    b = torch.load(resumed, weights_only=True)["state_dict"]
    for k in a:
        assert torch.equal(a[k], b[k]), k
    with pytest.raises(ValueError, match="settings differ"):
        train(small_dataset, tmp_path / "split", profile("ci", batch_size=3), resume=True, progress=False)


def test_bad_settings(small_dataset, tmp_path):
    with pytest.raises(ValueError, match="multiple of 4"):
        train(small_dataset, tmp_path / "r", profile("ci", filters=6), progress=False)
    with pytest.raises(ValueError, match="no CUDA" if not torch.cuda.is_available() else "never"):
        train(small_dataset, tmp_path / "r2", profile("ci", device="cuda"), progress=False)
    with pytest.raises(ValueError, match="--resume"):
        train(small_dataset, tmp_path / "r3", profile("ci"), resume=True, progress=False)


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
    with pytest.raises(training.DeadErrorBranchError, match="lower --lr-start"):
        train(small_dataset, tmp_path / "dead", cfg, progress=False)
    assert (tmp_path / "dead" / "checkpoint.pt").exists()
