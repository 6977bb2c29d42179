"""Benchmarks: how fast the environment (and later the policies and training) run on this machine.

Numbers from here go into the README with the command that produced them; tests never assert timings.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import platform
import time

import numpy as np
import torch
from rllabel.profiles import NBA, profile


def bench_env(dataset, num_envs: int = 512, decisions: int = 100, warmup: int = 5, seed: int = 0,
              threads: int | None = None) -> dict:
    """Label-decisions per second of the TorchRL environment under uniform random actions.

    Every reward term and observation is computed, as in training. A label-decision is one present
    label's decision (its 5 physics steps, rays, crossings, observation), so the figure is comparable
    across data sets with different object counts.
    """
    from rllabel.envs import make_env

    if threads:
        torch.set_num_threads(threads)
    env = make_env(dataset, "all", num_envs=num_envs, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    td = env.reset()
    shape = env.action_spec["agents", "action"].shape

    raw_decision = RawMujocoDecision(env.world)

    def run(n, timed=False):
        nonlocal td
        labels, env_s, raw_s = 0, 0.0, 0.0
        for _ in range(n):
            if timed:  # the yardstick's decision from the same state, interleaved so both see the same machine
                raw_s += raw_decision()
            t0 = time.perf_counter()
            labels += int(env.world.obs.present.sum())
            td.set(("agents", "action"), torch.rand(shape, generator=gen) * 2 - 1)
            _, td = env.step_and_maybe_reset(td)
            env_s += time.perf_counter() - t0
        return labels, env_s, raw_s

    run(warmup)
    env.world.profile = prof = {}
    labels, wall, raw = run(decisions, timed=True)
    env.world.profile = None
    rays, cross = sum(prof.pop("_rays_thread", [0.0])), sum(prof.pop("_crossings_thread", [0.0]))
    geo = prof.get("geometry_s", 0.0)
    ray_share = rays / max(rays + cross, 1e-12)
    parts = {
        "mujoco": prof.get("mujoco_s", 0.0), "occlusion_rays": geo * ray_share, "crossings": geo * (1 - ray_share),
        "observation": prof.get("observation_s", 0.0),
    }
    parts["reward_and_python"] = max(prof.get("step_s", 0.0) - sum(parts.values()), 0.0)
    parts["torchrl_wrapper"] = max(wall - prof.get("step_s", 0.0), 0.0)
    return {
        "benchmark": "env",
        "dataset": dataset.name,
        "num_envs": num_envs,
        "decisions": decisions,
        "num_slots": env.num_slots,
        "wall_s": wall,
        "env_decisions_per_s": decisions * num_envs / wall,
        "physics_steps_per_s": decisions * num_envs * env.config.physics_steps_per_decision / wall,
        "label_decisions_per_s": labels / wall,
        "raw_mujoco_s": raw,
        "env_over_raw_mujoco": wall / max(raw, 1e-12),
        "breakdown_pct": {k: 100 * v / wall for k, v in parts.items()},
        "cpu": cpu_model(), "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
    }


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one)."""
    try:
        for line in open("/proc/cpuinfo"):
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


class RawMujocoDecision:
    """One decision of the same batch stepped by ``mujoco.rollout`` alone, from the environment's current
    state: the same model, threads and state, zero motor forces, the objects held where they are (no
    geometry, observation or reward). The environment's yardstick: the cheapest any MuJoCo-backed version
    of the task can be. The benchmark times one of these before every environment decision, so that the
    two timings share the machine's state (a separate pass after the run measured +-20 % between runs)."""

    def __init__(self, world):
        from mujoco import rollout

        from rllabel.scene.sim import CONTROL_SPEC

        self.world, self._rollout, self._spec = world, rollout.rollout, CONTROL_SPEC
        self()  # the first call starts the thread pool

    def __call__(self) -> float:
        phys = self.world.physics
        b, m = self.world.num_envs, self.world.num_slots
        nsub = self.world.config.physics_steps_per_decision
        mocap = np.asarray(phys.mocap).reshape(b, 1, -1)
        control = np.concatenate([np.zeros((b, nsub, 2 * m)), np.repeat(mocap, nsub, 1)], -1)
        state = phys.state.copy()
        t0 = time.perf_counter()
        self._rollout(phys.model, phys.datas, state, control, control_spec=self._spec, persistent_pool=True)
        return time.perf_counter() - t0


def write_json(result: dict, path: str | None) -> None:
    if path:
        with open(path, "w") as f:
            json.dump(result, f, indent=2)


def format_env(result: dict) -> str:
    return "\n".join([
        f"dataset: {result['dataset']}  envs: {result['num_envs']}  slots: {result['num_slots']}  decisions: {result['decisions']}",
        f"wall_s: {result['wall_s']:.2f}",
        f"env_decisions_per_s: {result['env_decisions_per_s']:.0f}",
        f"physics_steps_per_s: {result['physics_steps_per_s']:.0f}",
        "breakdown of a decision (% of wall time): " + ", ".join(f"{k} {v:.1f}" for k, v in result["breakdown_pct"].items()),
        f"raw_mujoco_s: {result['raw_mujoco_s']:.3f} (the same decisions stepped by mujoco.rollout alone, interleaved)",
        f"env_over_raw_mujoco: {result['env_over_raw_mujoco']:.2f}",
        f"label_decisions_per_s: {result['label_decisions_per_s']:.0f}",
    ])


# --- bench policy ---------------------------------------------------------------------------------------------
POLICY_SWEEP = (10, 20, 50, 100, 200)
ONNX_REFERENCE_LABELS = 20
"""``bench policy`` always measures onnxruntime at this many labels (its last line, which scripts parse)."""


class _TimedPolicy:
    """Wraps a policy callable: records each call's wall time and, optionally, its inputs."""

    def __init__(self, fn, keep_inputs: bool = False):
        self.fn, self.keep_inputs = fn, keep_inputs
        self.config = getattr(fn, "config", None)
        self.times: list[float] = []
        self.inputs: list[tuple] = []

    def __call__(self, own, neighbours, mask):
        t0 = time.perf_counter()
        out = self.fn(own, neighbours, mask)
        self.times.append(time.perf_counter() - t0)
        if self.keep_inputs:
            self.inputs.append((own, neighbours, mask))
        return out


def _stats_ms(seconds) -> dict:
    a = np.asarray(seconds, float) * 1e3
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "mean": float(a.mean()), "n": int(a.size)}


def _timed(fn, args_list) -> list[float]:
    out = []
    for args in args_list:
        t0 = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - t0)
    return out


def _bench_scene(n: int, decisions: int, seed: int, cfg):
    """Physics-rate object tracks of a synthetic court scene with ``n`` objects, long enough for ``decisions``."""
    from rllabel.data.scenes import SCENE_DT, SCENE_FRAMES
    from rllabel.data.synthetic import synthetic_scene
    from rllabel.envs.scene_bank import make_bank

    steps = cfg.physics_steps_per_decision
    rows = max(SCENE_FRAMES, int(np.ceil(decisions * steps / cfg.physics_steps_per_row)) + 3)
    sc = synthetic_scene(n, num_frames=rows, seed=seed, dt=SCENE_DT)
    bank = make_bank([sc], cfg.layout.physics_dt, steps, cfg.physics_steps_per_row, cfg.interpolate_objects)
    return bank.positions[0], bank.velocities[0]


def bench_policy(checkpoint=None, labels=POLICY_SWEEP, decisions: int = 100, warmup: int = 5, seed: int = 0,
                 log=None) -> dict:
    """Per-frame latency of the learned policy (torch and onnxruntime) and of both force baselines.

    One core (``torch.set_num_threads(1)``, onnxruntime with one intra-op thread), synthetic court scenes
    with ``labels`` objects (the data sets have at most ~20 at once). Per label count:

    * ``rl_onnx``: onnxruntime inference of one decision (the policy call inside the placer);
    * ``placer_frame``: the whole :class:`rllabel.runtime.LabelPlacer` frame on which a decision falls
      (input checks, K-nearest-neighbour search and observation, inference, 5 physics steps of dynamics);
    * ``placer_90hz``: the mean cost of a frame at 90 Hz (one in nine frames carries a decision);
    * ``rl_torch``: the TorchRL actor as the evaluation runs it (TensorDict, deterministic mode), and
      ``rl_torch_net`` the bare network, both on the same observations as onnxruntime;
    * ``force``: :class:`~rllabel.baselines.force.ForceBaseline` with the TUNED weights, one decision;
    * ``force_published``: one call of the authors' per-physics-step Force (it runs 5 times per decision).

    Without ``checkpoint``, ``policies/nba.pt`` is used if present, else a randomly initialised actor of the
    default (authors') size: the cost depends on the architecture, not the weights.
    """
    import tempfile
    from pathlib import Path

    from rllabel.baselines.force import TUNED, ForceBaseline
    from rllabel.baselines.force_published import ForcePublished
    from rllabel.envs.types import SceneView
    from rllabel.export import export_onnx, torch_actions
    from rllabel.geometry.camera import Camera
    from rllabel.models.policy import ModelConfig, actor_from_state, load_checkpoint, make_actor, policy_state
    from rllabel.runtime import LabelPlacer, OnnxPolicy

    log = log or (lambda s: None)
    labels = tuple(int(n) for n in labels)
    if not labels or min(labels) < 1:
        from rllabel.errors import RLLabelError

        raise RLLabelError(f"--labels needs positive label counts, got {labels}")
    old_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    tmp = tempfile.TemporaryDirectory()
    try:
        from rllabel.resources import shipped_policy

        shipped = shipped_policy("nba")
        if checkpoint is None and shipped.is_file() and not load_checkpoint(shipped).get("residual_force"):
            checkpoint = str(shipped)  # (a residual policy cannot be exported: time the architecture instead)
        if checkpoint is None:
            dims, mcfg = (54, 13, 2), ModelConfig()
            ckpt = Path(tmp.name) / "random.pt"
            torch.save(policy_state(make_actor(*dims, mcfg), dims, mcfg, "nba"), ckpt)
            policy_name = "random-init actor, default size (timing depends on the architecture only)"
        else:
            ckpt, policy_name = Path(checkpoint), str(checkpoint)
        onnx_path = Path(tmp.name) / "policy.onnx"
        exported = export_onnx(ckpt, onnx_path)
        actor, dims, mcfg = actor_from_state(load_checkpoint(ckpt), ckpt)
        actor.eval()
        net = actor.module[0].module
        onnx_policy = OnnxPolicy(onnx_path, threads=1)
        cfg = onnx_policy.config
        trained_on = onnx_policy.metadata.get("dataset", "nba")
        force = ForceBaseline(cfg, TUNED[profile(trained_on, default=NBA).key])
        force_pub = ForcePublished(cfg.layout)
        cam = Camera.default(1)
        sweep = list(labels) + ([ONNX_REFERENCE_LABELS] if ONNX_REFERENCE_LABELS not in labels else [])
        rows = []
        total = decisions + warmup
        for n in sweep:
            pos, vel = _bench_scene(n, total + 1, seed, cfg)
            ids = np.arange(n)
            step = cfg.physics_steps_per_decision
            # The placer at 10 Hz: every frame carries one decision (the worst frames of an app).
            timed = _TimedPolicy(onnx_policy, keep_inputs=True)
            placer = LabelPlacer(timed, config=cfg)
            frame = []
            for d in range(total):
                k = d * step
                t0 = time.perf_counter()
                placer.update(ids, pos[k], vel[k], dt=cfg.decision_dt)
                frame.append(time.perf_counter() - t0)
            inputs = timed.inputs[warmup:]
            # 90 Hz frames over (up to) 2 s: the amortised cost an app pays per rendered frame.
            placer90 = LabelPlacer(onnx_policy, config=cfg)
            f90 = []
            t_app, n90 = 0.0, min(180, int(total * cfg.decision_dt * 90))
            for _ in range(n90):
                k = min(int(t_app / cfg.layout.physics_dt + 1e-9), pos.shape[0] - 1)
                t0 = time.perf_counter()
                placer90.update(ids, pos[k], vel[k], dt=1 / 90)
                f90.append(time.perf_counter() - t0)
                t_app += 1 / 90

            def net_call(own, neigh, mask):
                with torch.no_grad():
                    loc, _ = net(torch.from_numpy(own), torch.from_numpy(neigh), torch.from_numpy(mask))
                    return torch.tanh(loc).numpy()

            _timed(net_call, inputs[:warmup])
            t_net = _timed(net_call, inputs)
            _timed(lambda *a: torch_actions(actor, *a), inputs[:warmup])
            t_torch = _timed(lambda *a: torch_actions(actor, *a), inputs)
            rng = np.random.default_rng(seed)
            views = []
            for d in range(total):
                k = d * step
                off = rng.uniform(-0.5, 0.5, (1, n, 2))
                views.append((None, SceneView(cam, pos[k][None], vel[k][None], np.ones((1, n), bool), off,
                                              np.zeros((1, n, 2)), np.ones((1, n), bool))))
            force.reset(1, n)
            t_force = _timed(force, views)[warmup:]
            t_pub = _timed(force_pub, views)[warmup:]
            row = {
                "labels": n,
                "rl_torch_ms": _stats_ms(t_torch), "rl_torch_net_ms": _stats_ms(t_net),
                "rl_onnx_ms": _stats_ms(timed.times[warmup:]),
                "placer_frame_ms": _stats_ms(frame[warmup:]), "placer_90hz_ms": _stats_ms(f90),
                "force_ms": _stats_ms(t_force), "force_published_ms": _stats_ms(t_pub),
                "in_sweep": n in labels,
            }
            row["rl_onnx_us_per_label"] = 1e3 * row["rl_onnx_ms"]["median"] / n
            rows.append(row)
            log(f"labels {n}: onnx {row['rl_onnx_ms']['median']:.3f} ms, frame {row['placer_frame_ms']['median']:.3f} ms")
        ref = next(r for r in rows if r["labels"] == ONNX_REFERENCE_LABELS)
        return {
            "benchmark": "policy", "policy": policy_name, "model": {"dims": list(dims), "embed": mcfg.embed,
                                                                     "hidden": mcfg.hidden, "heads": mcfg.heads},
            "parity_max_abs_diff": exported["max_abs_diff"], "num_neighbours": cfg.observation.num_neighbours,
            "decisions": decisions, "warmup": warmup, "threads": 1, "labels": list(labels),
            "rows": [r for r in rows if r["in_sweep"]],
            "onnx_ms_per_frame_20": ref["rl_onnx_ms"]["median"],
            "placer_frame_ms_20": ref["placer_frame_ms"]["median"],
            "reference_matmul_ms": (mm := reference_matmul_ms()),
            "onnx_over_reference_20": ref["rl_onnx_ms"]["median"] / mm,
            "versions": _versions(), "cpu": cpu_model(), "cpu_count": os.cpu_count(), "machine": platform.machine(),
        }
    finally:
        torch.set_num_threads(old_threads)
        tmp.cleanup()


def _versions() -> dict:
    import onnxruntime

    return {"torch": torch.__version__, "onnxruntime": onnxruntime.__version__, "numpy": np.__version__}


def format_policy(result: dict) -> str:
    """The latency table (median / p99 ms per frame, one core), ending with ``onnx_ms_per_frame_20``."""
    cols = [("rl_torch_ms", "RL torch (TorchRL)"), ("rl_torch_net_ms", "RL torch (net)"),
            ("rl_onnx_ms", "RL onnxruntime"), ("placer_frame_ms", "placer decision frame"),
            ("force_ms", "force (tuned)"), ("force_published_ms", "force-published")]
    lines = [f"policy: {result['policy']}",
             f"one core; {result['decisions']} decisions per size; K = {result['num_neighbours']} neighbours; "
             "median / p99 in ms per frame",
             "| labels | " + " | ".join(c[1] for c in cols) + " | placer @90 Hz (mean) | onnx us/label |",
             "|---" * (len(cols) + 3) + "|"]
    for r in result["rows"]:
        cells = [f"{r[k]['median']:.3f} / {r[k]['p99']:.3f}" for k, _ in cols]
        lines.append(f"| {r['labels']} | " + " | ".join(cells)
                     + f" | {r['placer_90hz_ms']['mean']:.3f} | {r['rl_onnx_us_per_label']:.1f} |")
    lines += [
        "placer decision frame = the whole LabelPlacer.update of a frame with a decision (neighbour search, "
        "observation, onnxruntime, dynamics); force-published runs every physics step (5 calls per decision).",
        f"parity_max_abs_diff: {result['parity_max_abs_diff']:.3g}",
        f"reference_matmul_ms: {result['reference_matmul_ms']:.4f} (numpy float32 512 x 512 matmul, one thread, this run)",
        f"onnx_over_reference_20: {result['onnx_over_reference_20']:.3f}",
        f"onnx_ms_per_frame_20: {result['onnx_ms_per_frame_20']:.4f}",
    ]
    return "\n".join(lines)


def reference_matmul_ms(size: int = 512, repeats: int = 30) -> float:
    """Median ms of one single-thread float32 ``size`` x ``size`` matmul in numpy: the in-run yardstick that
    makes a latency comparable across machines of different speed."""
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((size, size), np.float32), rng.standard_normal((size, size), np.float32)
    with threadpool_limits(limits=1, user_api="blas"):
        a @ b
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            a @ b
            times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


# --- the PPO update's efficiency ---------------------------------------------------------------------------
SHIPPED_DIMS = (54, 14, 2)
"""Observation and action sizes of the shipped NBA policy (3 stacked self vectors of 18, 13 + 1 overlap
values per neighbour, 2 action components): the shapes a PPO minibatch of the shipped recipe has."""


def resolve_device(device: str) -> str:
    """'cpu', 'cuda' or 'auto' (CUDA where there is one) as a torch device name; 'cuda' without CUDA is
    refused in one line rather than failing deep inside a kernel."""
    from rllabel.errors import RLLabelError

    if device not in ("cpu", "cuda", "auto"):
        raise RLLabelError(f"--device takes cpu, cuda or auto, not {device!r}")
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cuda" and not torch.cuda.is_available():
        raise RLLabelError(f"--device cuda: this torch ({torch.__version__}) sees no CUDA device")
    return device


def ppo_update_parts(embed: int, hidden: int, device: str = "cpu", dims=SHIPPED_DIMS):
    """Actor, critic, ``ClipPPOLoss`` and Adam as the trainer builds them (``rllabel.training.update.
    make_learner``) for the shipped recipe (Gaussian head with the per-component ratio, squared value loss
    without value clipping, input standardisation), so that a timed step costs what a training step costs."""
    from rllabel.models.policy import ModelConfig, make_actor, make_critic
    from rllabel.training.config import train_config
    from rllabel.training.update import make_learner

    cfg = train_config("nba", recipe="rllabel", model=ModelConfig(embed=embed, hidden=hidden, input_norm=True))
    actor = make_actor(*dims, cfg.model, per_component_log_prob=cfg.ratio == "per-component").to(device)
    critic = make_critic(dims[0], dims[1], cfg.model).to(device)
    learner = make_learner(actor, critic, cfg, dims[2], torch.device(device))
    return learner.actor, learner.critic, learner.loss, learner.optim


def synthetic_samples(actor, n: int, dims=SHIPPED_DIMS, neighbours: int = 15, seed: int = 0, device: str = "cpu"):
    """A PPO buffer of ``n`` agent-steps with every entry the trainer's buffer holds (observation, the actor's
    sampled action, its log-probability, loc and scale, mask, value, advantage and value target): indexing a
    minibatch out of it costs what it costs in training. Random observations: the cost depends on the shapes."""
    from tensordict import TensorDict

    from rllabel.models.policy import ACTION, VALUE

    g = torch.Generator().manual_seed(seed)
    obs = TensorDict({"own": torch.randn(n, dims[0], generator=g),
                      "neighbours": torch.randn(n, neighbours, dims[1], generator=g),
                      "neighbour_mask": torch.rand(n, neighbours, generator=g) < 0.9}, batch_size=[n])
    td = TensorDict({"agents": TensorDict({"observation": obs, "mask": torch.ones(n, dtype=torch.bool)},
                                          batch_size=[n])}, batch_size=[n]).to(device)
    with torch.no_grad():
        actor(td)
    for key in (VALUE, ("agents", "advantage"), ("agents", "value_target")):
        td.set(key, torch.randn(n, 1, generator=g).to(device))
    assert td.get(ACTION).shape == (n, dims[2])
    return td


def _sync(device: str) -> None:
    if device == "cuda":
        torch.cuda.synchronize()


class _GlobalOnly:
    """Stands in for ``FlopCounterMode``'s per-module tracker, whose hooks fail on modules that hold a
    TensorDict (``ClipPPOLoss`` keeps its parameters in one): every count goes to the total only."""

    parents = {"Global"}

    def __enter__(self):
        return self

    def __exit__(self, *args):
        return None


def count_flops(fn, *args) -> int:
    """Floating-point operations of ``fn(*args)``, forward and backward, as ``FlopCounterMode`` counts them."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    counter.mod_tracker = _GlobalOnly()
    with counter:
        fn(*args)
    return int(counter.get_total_flops())


def interleaved_times(step, reference, reference_calls: int = 1, repeats: int = 30, min_repeats: int = 5,
                      time_limit_s: float = 3.0, warmup: int = 3, sync=None, threads: int | None = None,
                      clock=time.perf_counter, trace: list | None = None) -> tuple[list[float], list[float]]:
    """Seconds of ``step(i)`` and of ``reference()`` timed alternately: step, reference, step, reference, ...

    ``warmup`` untimed pairs of the same windows come first. A reference window is
    ``reference_calls`` calls back to back, its time divided by the calls, so that both windows last about as
    long and a process that takes a core for a moment is as likely to land in either. At most ``repeats``
    pairs, fewer (at least ``min_repeats``) once ``time_limit_s`` (wall clock) has passed. ``clock`` reads
    the seconds of a window (wall clock by default; ``time.process_time`` counts only the time this process
    ran). ``sync()`` runs before and after every window (a device's queue); where ``threads`` is given,
    torch's thread count is checked to be that before every window. The garbage collector is paused while
    timing. ``trace`` (a list) gets ``'step'``/``'reference'`` in the order the timed windows ran."""
    import gc

    sync = sync or (lambda: None)
    step_s, ref_s = [], []

    def window(what: str, i: int, timed: bool = True) -> float:
        if threads is not None and torch.get_num_threads() != threads:
            raise RuntimeError(f"torch runs {torch.get_num_threads()} threads, not the {threads} asked for")
        sync()
        t0 = clock()
        if what == "step":
            step(i)
        else:
            for _ in range(reference_calls):
                reference()
        sync()
        if timed and trace is not None:
            trace.append(what)
        return clock() - t0

    for i in range(warmup):
        window("step", i, timed=False), window("reference", i, timed=False)
    collecting = gc.isenabled()
    gc.disable()
    try:
        t_start = time.perf_counter()
        for i in range(repeats):
            if i >= min_repeats and time.perf_counter() - t_start > time_limit_s:
                break
            step_s.append(window("step", warmup + i))
            ref_s.append(window("reference", warmup + i) / reference_calls)
    finally:
        if collecting:
            gc.enable()
    return step_s, ref_s


def update_efficiency(embed: int = 64, hidden: int = 128, minibatch: int = 256, threads: int = 1,
                      device: str = "cpu", repeats: int = 40, seed: int = 0, loss_fn: str = "clipppo",
                      time_limit_s: float = 3.0, trace: list | None = None) -> dict:
    """Floating-point work per second of one PPO minibatch step over that of a square matmul of the same work.

    The step is the trainer's (``rllabel.training.ppo.train``): index a minibatch out of the buffer, run
    ``ClipPPOLoss`` (actor and critic forward), backward, Adam's step, read the three losses. Its work is
    counted by ``torch.utils.flop_counter.FlopCounterMode`` (matrix products; elementwise work is not
    counted, so it shows up as lost rate). The yardstick is ``torch.matmul`` of two n x n matrices with
    2 n^3 the same work, on the same threads (checked before every timed window) and device. 1.0 would mean
    the step runs its arithmetic as fast as one big matmul. ``loss_fn='plain'`` times the same step with the
    loss computed on plain tensors (:mod:`rllabel.training.fast_update`, the same numbers) instead of
    ``ClipPPOLoss``.

    Timing on a busy machine (:func:`interleaved_times`): after a warm-up of both, step and matmul alternate,
    at most ``repeats`` pairs in about ``time_limit_s`` seconds (at least 5 pairs), so that both see the same
    load; a matmul window repeats the product about as many times as one step lasts (3 at the shipped
    width), so that both windows are equally exposed. On one CPU thread each window is read in the process's
    CPU time (``time.process_time``: the step runs wholly in the calling thread, autograd's CPU backward
    included), so the moments another process holds the core drop out; with more threads, or on CUDA, it is
    wall time. The ratio is that of the fastest window of each: contention only ever slows a window down,
    so the minimum is the closest to the uncontended speed. On a 2-core machine running two 1-thread
    trainings (load 4 to 5), 12 runs at the shipped width gave 0.318 to 0.336, while the medians' ratio went
    from 0.264 to 0.325: there were stretches of seconds where the machine ran this process's code up to 2x
    slower in CPU time, the step (interpreter- and dispatch-bound) more than the matmul, and only the
    fastest windows stay out of them.

    Why the shipped width (64/128, minibatch 256) stays near a third of the matmul rate and cannot reach 0.6:
    its 68 matrix products are small (256 rows by 64 to 128 wide), and replayed alone, back to back, they
    already run at only 0.64 of the 808 x 808 matmul's rate (21 ms against 14 ms, ``eval/update_profile.py``,
    1 thread); around them, elementwise kernels, layout copies, the loss's own work and Python/autograd
    dispatch take about 16 of the step's 36 ms, none of it counted as work. Larger products amortise both:
    measured the same interleaved way on the same busy machine, 128/256 at minibatch 256 gave 0.64 to 0.70
    (the step at 42 GFLOP/s against 28 at 64/128; part of the gain is the 1254 x 1254 matmul's lower rate,
    60 against 86 GFLOP/s), 64/128 at minibatch 1024 0.44 to 0.50 and 128/256 at minibatch 1024 0.72 to 0.74.
    """
    from rllabel.training import fast_update

    device = resolve_device(device)
    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(seed)
        actor, _, loss, optim = ppo_update_parts(embed, hidden, device)
        samples = synthetic_samples(actor, 8 * minibatch, seed=seed, device=device)
        perm = torch.randperm(samples.shape[0]).to(device)
        tensors = fast_update.buffer_tensors(samples)

        def step(i: int) -> None:
            s = (i % 8) * minibatch
            if loss_fn == "plain":
                fast_update.minibatch_step(loss, optim, tensors, perm[s:s + minibatch])
                return
            lv = loss(samples[perm[s:s + minibatch]])
            total = lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]
            optim.zero_grad()
            total.backward()
            optim.step()
            [float(lv[k].detach()) for k in ("loss_objective", "loss_critic", "loss_entropy")]

        flops = count_flops(step, 0)
        size = max(int(round((flops / 2) ** (1 / 3))), 1)
        a, b = torch.randn(size, size, device=device), torch.randn(size, size, device=device)

        def matmul() -> None:
            a @ b

        sync = (lambda: _sync(device))
        # One thread on the CPU does all of the step's work (autograd's CPU backward runs in the calling
        # thread): its CPU time leaves out the moments other processes held the core.
        cpu_clock = device == "cpu" and threads == 1
        clock = time.process_time if cpu_clock else time.perf_counter
        # Warm-up (allocators, kernels, Adam's state), then as many matmuls per window as one step lasts.
        warm_step, warm_mm = interleaved_times(step, matmul, repeats=3, min_repeats=3, warmup=2, sync=sync,
                                               threads=threads, clock=clock)
        calls = int(min(max(round(min(warm_step) / max(min(warm_mm), 1e-9)), 1), 100))
        step_s, mm_s = interleaved_times(step, matmul, calls, repeats=repeats, min_repeats=min(5, repeats),
                                         time_limit_s=time_limit_s, warmup=0, sync=sync, threads=threads,
                                         clock=clock, trace=trace)
    finally:
        torch.set_num_threads(old_threads)
    t_step, t_mm = min(step_s), min(mm_s)
    mm_flops = 2 * size ** 3
    return {"embed": embed, "hidden": hidden, "minibatch": minibatch, "threads": threads, "device": device,
            "gflop": flops / 1e9, "flops": flops, "step_ms": 1e3 * t_step, "gflop_per_s": flops / t_step / 1e9,
            "step_ms_median": 1e3 * float(np.median(step_s)), "matmul_ms": 1e3 * t_mm,
            "matmul_ms_median": 1e3 * float(np.median(mm_s)), "matmul_size": size,
            "matmul_calls_per_window": calls, "matmul_gflop_per_s": mm_flops / t_mm / 1e9,
            "update_flops_over_matmul": (flops / t_step) / (mm_flops / t_mm),
            "update_flops_over_matmul_median": float((flops / np.median(step_s)) / (mm_flops / np.median(mm_s))),
            "repeats": len(step_s), "clock": "cpu" if cpu_clock else "wall", "loss_fn": loss_fn}


def format_update_efficiency(e: dict) -> list[str]:
    """The yardstick's lines of ``bench train`` (its ratio line is parsed by scripts)."""
    return [f"PPO minibatch step ({e['embed']}/{e['hidden']}, minibatch {e['minibatch']}, {e['threads']} thread(s), "
            f"{e['device']}; ClipPPOLoss forward + backward + Adam): {e['gflop']:.3f} GFLOP in {e['step_ms']:.1f} ms "
            f"= {e['gflop_per_s']:.1f} GFLOP/s; a {e['matmul_size']} x {e['matmul_size']} matmul of the same work: "
            f"{e['matmul_gflop_per_s']:.1f} GFLOP/s (fastest of {e.get('repeats', '?')} interleaved windows each, "
            f"{e.get('clock', 'wall')} time)",
            f"update_flops_over_matmul: {e['update_flops_over_matmul']:.2f}"]


def bench_train(dataset, workers=(1, 2), iterations: int = 4, num_envs: int = 64, horizon: int = 32,
                embed: int = 64, hidden: int = 128, seed: int = 0, minibatch: int = 256, device: str = "cpu",
                threads: int | None = None, log=None) -> dict:
    """End-to-end training throughput (agent-decisions per second: collection, GAE and PPO updates).

    Each setting runs ``iterations`` PPO updates (the recipe's head and epochs, the ``embed``/``hidden``
    network and ``minibatch``; one collection of ``num_envs x horizon`` decisions per update, every label
    controlled; ``threads`` torch threads, the trainer's default when None; the networks and updates on
    ``device``), either in this process (1 worker: TorchRL ``Collector``) or with environments spread over
    worker processes (TorchRL ``MultiSyncCollector``). No validation runs are timed. Each row also splits the
    wall time into collection (simulation and the actor's sampling), GAE (the critic) and PPO updates, from
    the run's log. Before the runs, :func:`update_efficiency` measures the PPO minibatch step against a
    matmul of the same work on the same threads and device.
    """
    import dataclasses
    import tempfile

    from rllabel.errors import RLLabelError
    from rllabel.models.policy import ModelConfig
    from rllabel.training.config import TrainConfig, train_config
    from rllabel.training.ppo import train

    if minibatch < 1:
        raise RLLabelError(f"--minibatch needs a positive number of agent-steps, got {minibatch}")
    if min(embed, hidden) < 1:
        raise RLLabelError(f"--embed and --hidden need positive widths, got {embed}/{hidden}")
    if threads is not None and threads < 1:
        raise RLLabelError(f"--threads needs a positive number of torch threads, got {threads}")
    device = resolve_device(device)
    # The training configuration's device field, where this rllabel's trainer has one.
    on_device = {"device": device} if "device" in {f.name for f in dataclasses.fields(TrainConfig)} else {}
    if device != "cpu" and not on_device:
        raise RLLabelError(f"--device {device}: this rllabel's trainer runs on the CPU only")
    # The update's yardstick, measured in the same run on the trainer's threads and device.
    threads = threads or TrainConfig().threads
    log = log or (lambda s: None)
    efficiency = update_efficiency(embed, hidden, minibatch, threads, device, seed=seed)
    log(format_update_efficiency(efficiency)[-1])
    rows = []
    for w in workers:
        probe = max(len(s.ids) for s in dataset.scenes)  # upper bound on labels per scene
        cfg = train_config(profile(dataset).key, seed=seed, num_envs=num_envs,
                           horizon=horizon, curriculum=((0.0, 10 ** 6),), eval_every=10 ** 9, workers=w,
                           total_steps=iterations * num_envs * horizon * probe, buffer_size=0, minibatch=minibatch,
                           model=ModelConfig(embed=embed, hidden=hidden), threads=threads, **on_device)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            summary = train(dataset, cfg, tmp, progress=False, tensorboard=False, log=lambda s: None,
                            profile_env=True)
            wall = time.perf_counter() - t0
            import csv

            records = list(csv.DictReader(open(Path(tmp) / "progress.csv")))
        split = {k: sum(float(r[f"time/{k}"]) for r in records) for k in ("collect_s", "gae_s", "update_s")}
        if w <= 1:  # collection = the simulation's step (its observation part apart) + the actor's inference
            env_step = sum(float(r["time/env_step_s"]) for r in records)
            split["observation_s"] = sum(float(r["time/observation_s"]) for r in records)
            split["simulation_s"] = env_step - split["observation_s"]
            split["inference_s"] = max(split["collect_s"] - env_step, 0.0)
        rows.append({"workers": w, "steps": summary["steps"], "iterations": summary["iterations"],
                     "wall_s": wall, "label_decisions_per_s": summary["steps"] / wall,
                     **split, **{f"{k[:-2]}_share": v / wall for k, v in split.items()}})
        log(f"workers {w}: {rows[-1]['label_decisions_per_s']:.0f} label-decisions/s ({wall:.1f} s)")
    return {"benchmark": "train", "dataset": dataset.name, "num_envs": num_envs, "horizon": horizon,
            "minibatch": minibatch, "device": device, "threads": threads, "model": {"embed": embed, "hidden": hidden},
            "rows": rows, "update_efficiency": efficiency, "cpu_count": os.cpu_count()}


def format_train(result: dict) -> str:
    lines = [f"dataset: {result['dataset']}  envs: {result['num_envs']}  horizon: {result['horizon']}  "
             f"network: {result['model']['embed']}/{result['model']['hidden']}  "
             f"minibatch: {result.get('minibatch', 1024)}  device: {result.get('device', 'cpu')}",
             "| collector workers | agent-steps | wall (s) | label-decisions/s | collection (simulation / observation "
             "/ inference) | GAE | PPO updates |",
             "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        parts = (f" ({r['simulation_share']:.0%} / {r['observation_share']:.0%} / {r['inference_share']:.0%})"
                 if "inference_share" in r else "")
        lines.append(f"| {r['workers']} | {r['steps']:,} | {r['wall_s']:.1f} | {r['label_decisions_per_s']:.0f} | "
                     f"{r['collect_share']:.0%}{parts} | {r['gae_share']:.0%} | {r['update_share']:.0%} |")
    last = result["rows"][-1]
    if "update_efficiency" in result:
        lines += format_update_efficiency(result["update_efficiency"])
    lines.append(f"train_label_decisions_per_s: {last['label_decisions_per_s']:.0f}")
    return "\n".join(lines)


def bench_env_sweep(labels=POLICY_SWEEP, decisions: int = 30, seed: int = 0, labels_per_batch: int = 5120) -> dict:
    """Environment throughput against the number of labels per scene, on synthetic court scenes.

    The batch holds about ``labels_per_batch`` labels whatever the scene size (so the per-label cost is
    compared at equal work per call); the court grows with the number of objects to keep their density.
    """
    from rllabel.data.registry import Dataset
    from rllabel.data.synthetic import synthetic_scene

    rows = []
    for n in labels:
        side = 28.0 * max(1.0, (n / 10) ** 0.5)
        scenes = [synthetic_scene(n, seed=seed + k, size=(side, side * 15 / 28)) for k in range(4)]
        ds = Dataset(f"synthetic-{n}", "court", scenes, {"train": [0, 1], "val": [2], "test": [3]}, synthetic=True)
        r = bench_env(ds, num_envs=max(4, labels_per_batch // n), decisions=decisions, warmup=3, seed=seed)
        rows.append({"labels": n, "num_envs": r["num_envs"], "label_decisions_per_s": r["label_decisions_per_s"],
                     "us_per_label_decision": 1e6 / r["label_decisions_per_s"]})
    return {"benchmark": "env-sweep", "rows": rows, "cpu_count": os.cpu_count()}


def format_env_sweep(result: dict) -> str:
    lines = ["| labels per scene | scenes per batch | label-decisions/s | us per label-decision |", "|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['labels']} | {r['num_envs']} | {r['label_decisions_per_s']:.0f} | {r['us_per_label_decision']:.1f} |")
    return "\n".join(lines)
