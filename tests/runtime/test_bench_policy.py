"""``rllabel bench policy`` runs end to end (tiny sizes; the timings themselves are never asserted)."""

from __future__ import annotations

import json

from rllabel.cli import main


def test_bench_policy_cli(tiny_ckpt, tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(["bench", "policy", "--labels", "3,7", "--decisions", "3", "--checkpoint", str(tiny_ckpt),
               "--json", str(out)])
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("onnx_ms_per_frame_20: ") and float(lines[-1].split(": ")[1]) > 0
    assert lines[-2].startswith("onnx_over_reference_20: ") and float(lines[-2].split(": ")[1]) > 0
    result = json.loads(out.read_text())
    assert result["reference_matmul_ms"] > 0
    assert [r["labels"] for r in result["rows"]] == [3, 7]  # 20 measured for the last line, not tabulated
    for key in ("rl_torch_ms", "rl_onnx_ms", "placer_frame_ms", "force_ms", "force_published_ms"):
        assert {"median", "p99"} <= set(result["rows"][0][key])


def test_bench_policy_bad_labels(capsys):
    assert main(["bench", "policy", "--labels", "ten"]) == 2
    assert "--labels" in capsys.readouterr().err


def test_bench_env_reports_its_yardstick_and_breakdown(capsys):
    assert main(["bench", "env", "--dataset", "synthetic-court", "--num-envs", "4", "--decisions", "3"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("label_decisions_per_s: ")
    assert lines[-2].startswith("env_over_raw_mujoco: ") and float(lines[-2].split(": ")[1]) > 1
    shares = dict(kv.rsplit(" ", 1) for kv in next(l for l in lines if l.startswith("breakdown")).split(": ", 1)[1].split(", "))
    assert set(shares) == {"mujoco", "occlusion_rays", "crossings", "observation", "reward_and_python", "torchrl_wrapper"}
    assert 95 <= sum(float(v) for v in shares.values()) <= 101
