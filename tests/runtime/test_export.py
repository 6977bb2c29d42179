"""``rllabel export``: one self-contained ONNX file whose actions match the torch policy within 1e-5."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rllabel.cli import main
from rllabel.errors import RLLabelError
from rllabel.export import PARITY_TOL, export_onnx, parity_check, random_inputs, torch_actions
from rllabel.models.policy import ModelConfig, make_actor

from runtime_helpers import DIMS, save_checkpoint, tiny_actor


def test_parity_onnx_vs_torch_many_sizes(tiny_onnx):
    """Random observations, N from 1 to 200 and K from 1 to 40: |onnxruntime - TorchRL actor| <= 1e-5."""
    import onnxruntime as ort

    actor = tiny_actor()
    sess = ort.InferenceSession(str(tiny_onnx), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(123)
    worst, biggest = 0.0, 0.0
    for n, k in [(1, 15), (3, 15), (20, 15), (200, 15), (5, 1), (9, 40)]:
        own, neigh, mask = random_inputs(rng, n, k, DIMS[0], DIMS[1])
        ref = torch_actions(actor, own, neigh, mask)
        out = sess.run(["action"], {"own": own, "neighbours": neigh, "neighbour_mask": mask})[0]
        assert out.shape == (n, 2) and np.isfinite(out).all()
        worst = max(worst, float(np.abs(out - ref).max()))
        biggest = max(biggest, float(np.abs(ref).max()))
    assert worst <= PARITY_TOL
    assert biggest > 0.2  # the scaled-up actor really acts: the check does not compare near-zeros


def test_padded_neighbours_do_not_matter(tiny_onnx):
    import onnxruntime as ort

    sess = ort.InferenceSession(str(tiny_onnx), providers=["CPUExecutionProvider"])
    own, neigh, mask = random_inputs(np.random.default_rng(0), 4, 15, DIMS[0], DIMS[1])
    a = sess.run(["action"], {"own": own, "neighbours": neigh, "neighbour_mask": mask})[0]
    neigh2 = neigh.copy()
    neigh2[~mask] = 1e3
    b = sess.run(["action"], {"own": own, "neighbours": neigh2, "neighbour_mask": mask})[0]
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_default_size_parity_and_metadata(tmp_path):
    """The authors' network size exports too, and the file carries the task settings for the runtime."""
    import onnx

    cfg = ModelConfig()
    ckpt = save_checkpoint(tmp_path / "big.pt", make_actor(*DIMS, cfg), cfg)
    res = export_onnx(ckpt, tmp_path / "big.onnx")
    assert res["max_abs_diff"] <= PARITY_TOL
    proto = onnx.load(str(tmp_path / "big.onnx"))
    assert not any(t.data_location == onnx.TensorProto.EXTERNAL for t in proto.graph.initializer)  # self-contained
    meta = {p.key: p.value for p in proto.metadata_props}
    assert meta["rllabel_format"] == "rllabel-onnx-1"
    conf = json.loads(meta["rllabel_config"])
    assert conf["layout"]["square_half"] == 1.2 and conf["move_unit"] == 3.0
    assert conf["observation"]["num_neighbours"] == 15
    dims = {i.name: [d.dim_param or d.dim_value for d in i.type.tensor_type.shape.dim] for i in proto.graph.input}
    assert dims == {"own": ["N", 54], "neighbours": ["N", "K", 13], "neighbour_mask": ["N", "K"]}


def test_stu_settings(tiny_ckpt, tmp_path):
    from rllabel.runtime import OnnxPolicy

    export_onnx(tiny_ckpt, tmp_path / "stu.onnx", dataset="stu")
    pol = OnnxPolicy(tmp_path / "stu.onnx")
    assert pol.config.layout.square_half == 1.5 and pol.config.move_unit == 2.0


def test_cli_export(tiny_ckpt, tmp_path, capsys):
    out = tmp_path / "policy.onnx"
    assert main(["export", "--checkpoint", str(tiny_ckpt), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(l for l in text.splitlines() if l.startswith("max_abs_diff: "))
    assert float(line.split(": ")[1]) <= PARITY_TOL
    assert out.is_file()


def test_cli_export_errors(tmp_path, capsys):
    assert main(["export", "--checkpoint", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "p.onnx")]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "Traceback" not in err
    assert not (tmp_path / "p.onnx").exists()


def test_failed_parity_exits_2_and_writes_nothing(tiny_ckpt, tmp_path, monkeypatch, capsys):
    import rllabel.export as ex

    monkeypatch.setattr(ex, "parity_check", lambda *a, **k: 1e-3)
    out = tmp_path / "bad.onnx"
    assert main(["export", "--checkpoint", str(tiny_ckpt), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert "max_abs_diff: 0.001" in captured.out
    assert "parity check failed" in captured.err
    assert not out.exists() and not list(tmp_path.glob("*.tmp"))


def test_parity_check_detects_a_different_model(tiny_onnx):
    other = tiny_actor(seed=1)
    assert parity_check(other, tiny_onnx, DIMS) > PARITY_TOL


def test_residual_policies_are_refused_clearly(tmp_path):
    import torch

    from rllabel.errors import RLLabelError
    from rllabel.export import export_onnx
    from rllabel.models.policy import ModelConfig, make_actor, policy_state

    cfg = ModelConfig(embed=16, hidden=32)
    path = tmp_path / "res.pt"
    torch.save(policy_state(make_actor(56, 13, 2, cfg), (56, 13, 2), cfg, "nba", {"residual_force": "nba"}), path)
    import pytest

    with pytest.raises(RLLabelError, match="residual policy"):
        export_onnx(path, tmp_path / "x.onnx")


def test_input_standardisation_is_part_of_the_network_and_of_its_export(tmp_path):
    """``ModelConfig.input_norm``: the encoder standardises its inputs by the fixed statistics it holds (the
    same as feeding standardised, clipped inputs to the network without it), and the ONNX file computes it."""
    import torch

    from rllabel.models.encoder import NORM_CLIP
    from rllabel.models.policy import actor_net

    from runtime_helpers import TINY

    cfg = ModelConfig(**{**TINY.__dict__, "input_norm": True})
    torch.manual_seed(0)
    actor = make_actor(*DIMS, cfg)
    plain = make_actor(*DIMS, TINY)
    plain.load_state_dict({k: v for k, v in actor.state_dict().items() if "shift" not in k and "scale" not in k})
    net = actor_net(actor)
    net.loc.weight.data.mul_(100.0)
    actor_net(plain).loc.weight.data.mul_(100.0)
    rng = np.random.default_rng(1)
    stats = []
    for dim in DIMS[:2]:  # (mean, std) of the own features, then of the neighbour features
        stats += [torch.tensor(rng.normal(0, 0.3, dim), dtype=torch.float32),
                  torch.tensor(rng.uniform(0.02, 0.5, dim), dtype=torch.float32)]
    net.encoder.set_input_norm(*stats)
    own, neigh, mask = random_inputs(rng, 6, 15, DIMS[0], DIMS[1])
    z_own = np.clip((own - stats[0].numpy()) / stats[1].numpy(), -NORM_CLIP, NORM_CLIP).astype(np.float32)
    z_nb = np.clip((neigh - stats[2].numpy()) / stats[3].numpy(), -NORM_CLIP, NORM_CLIP).astype(np.float32)
    np.testing.assert_allclose(torch_actions(actor, own, neigh, mask), torch_actions(plain, z_own, z_nb, mask),
                               atol=1e-5)
    ckpt = save_checkpoint(tmp_path / "norm.pt", actor.eval(), cfg)
    res = export_onnx(ckpt, tmp_path / "norm.onnx")
    assert res["max_abs_diff"] <= PARITY_TOL
