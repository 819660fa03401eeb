"""The training levers beyond the paper (config.TrainConfig: lr_shape, optimizer, weight_decay, grad_clip,
ema_decay, error_lr_scale): each off by default, each doing what it says, each resuming exactly."""

import dataclasses
import itertools

import pytest
import torch

from bodyimage_lite import runs
from bodyimage_lite.config import SettingError, TrainConfig, profile
from bodyimage_lite.model import BodyImageNet
from bodyimage_lite.schedules import lr_at
from bodyimage_lite.training import WeightAverage, make_optimizer, train


def _weights(path):
    return torch.load(path, weights_only=True)["state_dict"]


def test_the_defaults_are_the_papers_recipe():
    cfg = TrainConfig()
    assert (cfg.lr_shape, cfg.optimizer, cfg.weight_decay) == ("linear", "adam", 0.0)
    assert (cfg.grad_clip, cfg.ema_decay, cfg.error_lr_scale) == (0.0, 0.0, 1.0)
    opt = make_optimizer(BodyImageNet(), cfg)
    assert type(opt) is torch.optim.Adam and len(opt.param_groups) == 1


def test_the_cosine_shape_has_the_same_ends_and_falls_slower_first():
    cos = profile("quick", iterations=1001, lr_shape="cosine")
    lin = dataclasses.replace(cos, lr_shape="linear")
    assert lr_at(cos, 0) == pytest.approx(cos.lr_start) and lr_at(cos, 1000) == pytest.approx(cos.lr_end)
    assert lr_at(cos, 500) == pytest.approx(lr_at(lin, 500))  # both halfway at half the run
    assert lr_at(cos, 100) > lr_at(lin, 100) and lr_at(cos, 900) < lr_at(lin, 900)
    lrs = [lr_at(cos, i) for i in range(1001)]
    assert all(a >= b for a, b in itertools.pairwise(lrs))


def test_the_error_branch_gets_its_own_lr_and_adamw_its_decay():
    model = BodyImageNet()
    opt = make_optimizer(model, profile("quick", optimizer="adamw", weight_decay=0.01, error_lr_scale=0.5))
    assert type(opt) is torch.optim.AdamW and opt.param_groups[0]["weight_decay"] == 0.01
    scales = [g["lr_scale"] for g in opt.param_groups]
    assert scales == [1.0, 0.5]
    assert {id(p) for p in opt.param_groups[1]["params"]} == {id(p) for p in model.error_branch.parameters()}
    assert sum(len(g["params"]) for g in opt.param_groups) == len(list(model.parameters()))


def test_the_weight_average_follows_the_weights_with_its_decay():
    model = BodyImageNet(dataclasses.replace(BodyImageNet().config, filters=8))
    avg = WeightAverage(model, decay=0.5)
    w0 = {k: v.clone() for k, v in model.state_dict().items()}
    with torch.no_grad():
        for p in model.parameters():
            p.add_(1.0)
    avg.update(model)  # step 0: d = min(0.5, 1/10) = 0.1, so the average moves 90 % of the way
    for k, v in avg.state_dict().items():
        assert torch.allclose(v, w0[k] + 0.9 * (model.state_dict()[k] - w0[k]), atol=1e-6), k


def test_an_averaged_run_ships_its_average_and_resumes_exactly(small_dataset, tmp_path):
    cfg = profile(
        "ci", checkpoint_every=7, ema_decay=0.9, grad_clip=0.5, lr_shape="cosine", error_lr_scale=0.5
    )
    whole = train(small_dataset, tmp_path / "whole", cfg, progress=False)
    train(small_dataset, tmp_path / "split", cfg, progress=False, until=13)
    mid = runs.load_checkpoint(tmp_path / "split")
    assert mid.state["ema_steps"] == 13
    for k, v in mid.model().state_dict().items():  # a checkpoint is scored as its average
        assert torch.equal(v, mid.state["ema"][k]), k
    resumed = train(small_dataset, tmp_path / "split", cfg, resume=True, progress=False)
    a, b = _weights(whole.model_file), _weights(resumed.model_file)
    assert all(torch.equal(a[k], b[k]) for k in a)
    plain = train(small_dataset, tmp_path / "plain", dataclasses.replace(cfg, ema_decay=0.0), progress=False)
    c = _weights(plain.model_file)
    assert not all(torch.equal(a[k], c[k]) for k in a)  # the average is not the last weights


@pytest.mark.parametrize(
    "setting, value, words",
    [
        ("lr_shape", "step", "lr_shape must be"),
        ("optimizer", "sgd", "optimizer must be"),
        ("weight_decay", 0.01, "needs optimizer 'adamw'"),
        ("ema_decay", 1.0, "ema_decay must be in"),
        ("grad_clip", -1.0, "grad_clip must be"),
        ("error_lr_scale", 0.0, "error_lr_scale must be"),
    ],
)
def test_a_lever_set_wrong_is_refused_in_words(small_dataset, tmp_path, setting, value, words):
    with pytest.raises(SettingError, match=words) as e:
        train(small_dataset, tmp_path / "r", profile("ci", **{setting: value}), progress=False)
    assert e.value.setting == setting and not (tmp_path / "r" / "config.json").exists()
