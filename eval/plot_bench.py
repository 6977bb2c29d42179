"""Plot per-frame cost against the number of labels from `rllabel bench policy --json FILE`.

    python eval/plot_bench.py bench_policy.json docs/bench_policy.png
"""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(src: str, dst: str) -> None:
    d = json.load(open(src))
    rows = [r for r in d["rows"] if r.get("in_sweep", True)]
    n = [r["labels"] for r in rows]
    series = {
        "RL, onnxruntime": "rl_onnx_ms",
        "RL, torch (TorchRL actor)": "rl_torch_ms",
        "whole placer frame (neighbours + obs + ONNX + dynamics)": "placer_frame_ms",
        "force (tuned)": "force_ms",
        "force-published (5 frames per decision)": "force_published_ms",
    }
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for label, key in series.items():
        if key in rows[0]:
            ax.plot(n, [r[key]["median"] for r in rows], marker="o", label=label)
    ax.set_xlabel("labels")
    ax.set_ylabel("median ms per decision (one core)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("rllabel: cost against the number of labels")
    fig.tight_layout()
    fig.savefig(dst)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
