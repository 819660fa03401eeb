import pytest
import torch

from bodyimage_lite import flops
from bodyimage_lite.config import ModelConfig
from bodyimage_lite.hardware import CPU, peak_flops
from bodyimage_lite.losses import paper_losses
from bodyimage_lite.model import BodyImageNet, count_parameters, format_layer_table, glorot_init, layer_table
from bodyimage_lite.runs import ModelFileError, load_model, save_model


def test_parameter_count_is_the_authors():
    assert count_parameters(BodyImageNet()) == 162_918


def test_every_layer_output_shape():
    net = BodyImageNet()
    shapes = {}

    def record(name):
        def hook(module, inputs, output):
            shapes[name] = tuple(output.shape)

        return hook

    hooks = [
        m.register_forward_hook(record(name))
        for name, m in net.named_modules()
        if isinstance(m, (torch.nn.Linear, torch.nn.Conv2d))
    ]
    s, e = net(torch.zeros(2, 4))
    for h in hooks:
        h.remove()
    assert shapes["trunk.0"] == (2, 192) and shapes["trunk.2"] == (2, 576)
    for branch in ("image_branch", "error_branch"):
        assert shapes[f"{branch}.deconv.0"] == (2, 32, 15, 20)  # from 17x22
        assert shapes[f"{branch}.deconv.1"] == (2, 32, 30, 40)  # from 32x42
        assert shapes[f"{branch}.deconv.2"] == (2, 32, 66, 86)  # from 68x88
        assert shapes[f"{branch}.convs.0"] == (2, 16, 64, 84)
        assert shapes[f"{branch}.convs.1"] == (2, 8, 62, 82)
        assert shapes[f"{branch}.convs.2"] == (2, 3, 60, 80)
    assert s.shape == e.shape == (2, 3, 60, 80)
    assert (s >= 0).all() and (e >= 0).all()


@pytest.mark.parametrize("h, w, f", [(30, 40, 16), (120, 160, 8), (48, 64, 32)])
def test_output_size_and_filters_are_configurable(h, w, f):
    s, e = BodyImageNet(ModelConfig(height=h, width=w, filters=f))(torch.zeros(3, 4))
    assert s.shape == e.shape == (3, 3, h, w)


def test_model_files_load_safely_and_refuse_other_architectures(tmp_path):
    net = BodyImageNet(ModelConfig(filters=8))
    path = save_model(net, tmp_path / "m.pt", extra={"note": "x"})
    back, extra = load_model(path)
    assert extra == {"note": "x"}
    for a, b in zip(net.state_dict().values(), back.state_dict().values()):
        assert torch.equal(a, b)
    with pytest.raises(ModelFileError, match="predicts 60x80 images but the data are 30x40"):
        load_model(path, expect=ModelConfig(height=30, width=40))
    # Weights of another architecture under this file's config: a clear error, not a shape traceback.
    payload = torch.load(path, weights_only=True)
    payload["model_config"]["filters"] = 16
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(ModelFileError, match="do not fit"):
        load_model(tmp_path / "bad.pt")
    torch.save({"some": "thing"}, tmp_path / "foreign.pt")
    with pytest.raises(ModelFileError, match="not a bodyimage_lite model"):
        load_model(tmp_path / "foreign.pt")
    (tmp_path / "junk.pt").write_bytes(b"\x80\x04junk")
    with pytest.raises(ModelFileError, match="not a bodyimage_lite model"):
        load_model(tmp_path / "junk.pt")


def test_layer_table_accounts_for_every_parameter():
    rows = layer_table(config=ModelConfig())
    assert sum(r["params"] for r in rows) == 162918
    assert rows[1]["output"] == (576,)
    deconv = [r for r in rows if r["layer"].startswith("image_branch.deconv")]
    assert [r["input"][1:] for r in deconv] == [(17, 22), (32, 42), (68, 88)]
    assert rows[-1]["output"] == (3, 60, 80) and rows[-1]["activation"] == "ReLU"
    assert "162918" in format_layer_table(rows)


def test_glorot_init_is_the_authors():
    """TF1's tf.layers default: Glorot-uniform kernels, U(-a, a) with a = sqrt(6 / (fan_in + fan_out)), zero biases."""
    torch.manual_seed(0)
    net = BodyImageNet(ModelConfig(init="glorot"))
    conv = net.image_branch.deconv[1]  # 32 -> 32, 3x3
    fan_in = fan_out = 32 * 9
    bound = (6 / (fan_in + fan_out)) ** 0.5
    w = conv.weight.detach()
    assert float(w.abs().max()) <= bound and float(w.abs().max()) > 0.95 * bound
    assert float(w.var()) == pytest.approx(bound**2 / 3, rel=0.05)  # variance of U(-a, a)
    assert all(
        float(m.bias.abs().max()) == 0 for m in net.modules() if hasattr(m, "bias") and m.bias is not None
    )
    torch.manual_seed(0)
    default = BodyImageNet(ModelConfig())
    assert float(default.image_branch.deconv[1].weight.var()) < 0.5 * float(w.var())  # PyTorch's is smaller
    glorot_init(default)
    assert float(default.image_branch.deconv[1].bias.abs().max()) == 0
    with pytest.raises(ValueError, match="init must be"):
        BodyImageNet(ModelConfig(init="he"))


def test_the_step_flops_are_counted_from_the_network():
    """FlopCounterMode's forward count equals the layer table's by hand (2 x multiply-adds of every
    convolution and linear layer), and the backward pass costs about twice the forward."""
    net = BodyImageNet(ModelConfig())
    counted = flops.training_step_flops(net, 4, paper_losses)
    assert counted["forward"] == 4 * flops.forward_flops_by_hand(net)
    assert 1.5 < counted["backward"] / counted["forward"] < 2.1
    assert counted["total"] == counted["forward"] + counted["backward"]


def test_peak_rate_follows_the_vector_unit():
    avx2 = CPU("test", ("AVX2",), 2, 2000.0)
    assert peak_flops(avx2, 2, "fp32") == (
        2 * 2.0e9 * 32,
        "2 cores x 2.00 GHz x AVX2 2 FMA x 8 fp32 = 32 FLOP/cycle",
    )
    amx = CPU("test", ("AVX2", "AVX-512", "AVX512_BF16", "AMX-BF16"), 2, 2000.0)
    assert amx.has_bf16 and not avx2.has_bf16
    assert peak_flops(amx, 1, "bf16")[0] == 1024 * 2.0e9 and peak_flops(amx, 8, "fp32")[0] == 2 * 64 * 2.0e9
    assert peak_flops(CPU("test", (), 2, None), 2, "fp32") == (None, "clock unknown")
