"""The exported policy, run with onnxruntime, and the task settings stored beside its weights.

``rllabel export`` writes the environment settings the policy was trained with (layout, observation,
``move_unit``, no-move threshold) into the ONNX file's metadata, so a deployed placer is configured by the
file alone and can never pair a policy with the wrong dynamics.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np

from rllabel.envs.config import LabelEnvConfig, ObservationConfig
from rllabel.runtime.errors import PolicyFileError
from rllabel.scene.layout import Layout

ONNX_FORMAT = "rllabel-onnx-1"
"""Must equal ``rllabel.export.ONNX_FORMAT`` (kept here so the runtime never imports the torch side)."""
INPUT_NAMES = ("own", "neighbours", "neighbour_mask")
OUTPUT_NAME = "action"


def _known(cls, d: dict) -> dict:
    """The entries of ``d`` that are fields of dataclass ``cls`` (newer files may carry more)."""
    names = {f.name for f in fields(cls)}
    return {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names}


def config_from_metadata(meta: dict) -> LabelEnvConfig:
    """The :class:`LabelEnvConfig` an exported file was trained with (only what the runtime uses)."""
    try:
        d = json.loads(meta["rllabel_config"])
        return LabelEnvConfig(
            layout=Layout(**_known(Layout, d["layout"])),
            observation=ObservationConfig(**_known(ObservationConfig, d["observation"])),
            move_unit=float(d["move_unit"]), no_move_threshold=float(d["no_move_threshold"]),
            physics_steps_per_decision=int(d["physics_steps_per_decision"]),
        )
    except (KeyError, TypeError, ValueError) as err:
        raise PolicyFileError(f"the policy file's rllabel_config metadata is incomplete ({err})") from None


class OnnxPolicy:
    """Deterministic actions [N, 2] from observations, with onnxruntime on the CPU.

    ``threads`` is onnxruntime's intra-op thread count; 1 (the default) is fastest for the small per-frame
    batches of a placer and leaves the other cores to the application.
    """

    def __init__(self, path, threads: int = 1):
        import onnxruntime as ort

        p = Path(path)
        if not p.is_file():
            raise PolicyFileError(f"policy file {path} does not exist (write one with 'rllabel export')")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = max(1, int(threads))
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.log_severity_level = 3
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")  # no busy-waiting between frames
        try:
            self.session = ort.InferenceSession(str(p), opts, providers=["CPUExecutionProvider"])
        except Exception as err:  # protobuf parse errors, truncated files, unsupported operators
            raise PolicyFileError(f"policy file {path} cannot be loaded by onnxruntime "
                                  f"({type(err).__name__}: {str(err).splitlines()[0][:120]})") from None
        meta = dict(self.session.get_modelmeta().custom_metadata_map)
        if meta.get("rllabel_format") != ONNX_FORMAT:
            raise PolicyFileError(f"{path} is not an rllabel policy export (format {ONNX_FORMAT!r} expected); "
                                  "write one with 'rllabel export --checkpoint CKPT --out FILE'")
        self.metadata = meta
        self.config = config_from_metadata(meta)
        self.dims = tuple(json.loads(meta.get("dims", "[0, 13, 2]")))
        self.path = str(p)

    def __call__(self, own: np.ndarray, neighbours: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Actions [N, 2] for own [N, F], neighbours [N, K, 13] and neighbour_mask [N, K] (bool)."""
        feed = {
            "own": np.ascontiguousarray(own, np.float32),
            "neighbours": np.ascontiguousarray(neighbours, np.float32),
            "neighbour_mask": np.ascontiguousarray(mask, bool),
        }
        return self.session.run([OUTPUT_NAME], feed)[0]
