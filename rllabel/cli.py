"""The ``rllabel`` command line: one subcommand per user task.

Every failure a user can cause surfaces as :class:`~rllabel.errors.RLLabelError`; ``main`` prints it as
one line on stderr and exits with status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from rllabel.errors import RLLabelError
from rllabel.profiles import profile

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # no display: render offscreen (must be set before MuJoCo is imported)


def _load(spec: str):
    from rllabel.data import load_dataset

    ds = load_dataset(spec)
    if ds.notice:
        print(ds.notice, file=sys.stderr)
    return ds


def cmd_data_stats(args) -> None:
    from rllabel.data import format_table1, scene_stats

    from rllabel.data.paths import data_source

    print(f"data: {data_source()}", file=sys.stderr)
    ds = _load(args.dataset)
    stats = scene_stats(ds.scenes)
    if args.json:
        print(json.dumps(stats))
    else:
        print(format_table1(stats, ds.name))


def cmd_data_download(args) -> None:
    """Fetch (or copy with --from) the public files rllabel reads, verified against the pinned manifest."""
    from rllabel.data.download import download

    result = download(args.group, args.dir, args.source, log=lambda s: print(s, file=sys.stderr))
    print(f"{len(result['installed'])} file(s) installed, {len(result['present'])} already present, in "
          f"{result['dir']}")


def cmd_bench(args) -> None:
    from rllabel import bench

    if args.what == "all":  # make bench: the three benchmarks, each with its in-run yardstick, in one JSON
        ds = _load(args.dataset)
        result = {"env": bench.bench_env(ds, num_envs=args.num_envs, decisions=args.decisions, seed=args.seed)}
        print(bench.format_env(result["env"]))
        result["policy"] = bench.bench_policy(args.checkpoint, bench.POLICY_SWEEP if args.labels is None else
                                              _int_list(args.labels, "--labels"), decisions=args.decisions,
                                              seed=args.seed, log=lambda s: print(s, file=sys.stderr))
        print(bench.format_policy(result["policy"]))
        result["train"] = bench.bench_train(ds, [1], iterations=args.iterations, num_envs=32, seed=args.seed)
        print(bench.format_train(result["train"]))
        bench.write_json(result, args.json)
        return
    if args.what == "env" and args.labels:
        result = bench.bench_env_sweep(_int_list(args.labels, "--labels"), seed=args.seed)
        bench.write_json(result, args.json)
        print(bench.format_env_sweep(result))
        ds = _load(args.dataset)
        main_result = bench.bench_env(ds, num_envs=args.num_envs, decisions=args.decisions, seed=args.seed)
        print(bench.format_env(main_result))
    elif args.what == "env":
        ds = _load(args.dataset)
        result = bench.bench_env(ds, num_envs=args.num_envs, decisions=args.decisions, seed=args.seed)
        bench.write_json(result, args.json)
        print(bench.format_env(result))
    elif args.what == "policy":
        labels = bench.POLICY_SWEEP if args.labels is None else _int_list(args.labels, "--labels")
        result = bench.bench_policy(args.checkpoint, labels, decisions=args.decisions, seed=args.seed,
                                    log=lambda s: print(s, file=sys.stderr))
        bench.write_json(result, args.json)
        print(bench.format_policy(result))
    else:  # train
        ds = _load(args.dataset)
        workers = [1, 2] if args.workers is None else _int_list(args.workers, "--workers")
        result = bench.bench_train(ds, workers, iterations=args.iterations,
                                   num_envs=64 if args.num_envs == 512 else args.num_envs, seed=args.seed,
                                   embed=args.embed, hidden=args.hidden, minibatch=args.minibatch,
                                   device=args.device, threads=args.threads,
                                   log=lambda s: print(s, file=sys.stderr, flush=True))
        bench.write_json(result, args.json)
        print(bench.format_train(result))


def _int_list(text: str, flag: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise RLLabelError(f"{flag} takes comma-separated integers, got {text!r}") from None


def cmd_export(args) -> None:
    """Write the deterministic actor as one ONNX file and check it against torch (exit 2 if it differs)."""
    from pathlib import Path

    from rllabel.export import export_onnx

    if Path(args.out).is_dir():
        raise RLLabelError(f"--out {args.out} is a folder; give the ONNX file's path (e.g. {Path(args.out) / 'policy.onnx'})")
    result = export_onnx(args.checkpoint, args.out, dataset=args.dataset, log=print)
    print(f"wrote {result['path']} ({result['bytes'] / 1024:.0f} KiB; inputs own [N, {result['dims'][0]}], "
          f"neighbours [N, K, {result['dims'][1]}], neighbour_mask [N, K]; output action [N, 2])")


def cmd_eval(args) -> None:
    from rllabel.evaluation.harness import evaluate, parse_methods

    if args.suite:
        return cmd_eval_suite(args)
    methods = parse_methods(args.methods)
    if args.out:
        check_out_dir(args.out)
    ds = _load(args.dataset)
    result = evaluate(ds, args.split, methods, args.out, seed=args.seed, log=lambda s: print(s, file=sys.stderr),
                      yaw=args.yaw, frame=args.frame)
    from rllabel.evaluation.harness import format_table

    print(format_table(result))
    if args.out:
        print(f"wrote {args.out}/metrics.json, per_scene.csv, table.md and rollouts/", file=sys.stderr)


SUITE_METHODS = "no,force,authors,rl"
"""What ``--suite`` runs without ``--methods`` (whose eval default is no,force-published,force): a suite pairs
every method with force and the authors' policy."""


def cmd_eval_suite(args) -> None:
    """``rllabel eval --suite NAME``: every entry of a committed suite file (rllabel/evaluation/suite.py)."""
    from rllabel.evaluation.suite import format_suite, run_suite

    if not args.out:
        raise RLLabelError("--suite needs --out DIR (one folder per entry, suite.json and suite.md go there)")
    if args.yaw:
        raise RLLabelError("--yaw does not apply to --suite: the suite file fixes every entry's viewpoint")
    check_out_dir(args.out)
    entries = [e.strip() for e in args.entries.split(",") if e.strip()] if args.entries else None
    summary = run_suite(args.suite, args.out, SUITE_METHODS if args.methods == "no,force-published,force" else
                        args.methods, args.part, entries, seed=args.seed,
                        log=lambda s: print(s, file=sys.stderr), frame=args.frame)
    print(format_suite(summary))
    print(f"wrote {args.out}/suite.json, suite.md and one folder per entry", file=sys.stderr)


def cmd_train(args) -> None:
    """Train from a recipe file (default: the shipped policy's recipe for the data set), or resume a run."""
    from rllabel.training.launch import TrainRequest, run

    req = TrainRequest(recipe=args.recipe, sets=args.set or [], dataset=args.dataset, out=args.out,
                       resume=args.resume, force=args.force, seed=args.seed, total_steps=args.total_steps,
                       threads=args.threads, device=args.device, progress=not args.no_progress)
    summary = run(req, log=lambda s: print(s, file=sys.stderr), before_training=_register_experiments)
    out = summary["out"]
    if summary["interrupted"]:
        print(f"stopped at step {summary['steps']:,}; continue with: rllabel train --resume {out}")
        raise KeyboardInterrupt
    print(f"trained {summary['steps']:,} steps in {summary['wall_s'] / 60:.1f} min "
          f"({summary['steps_per_s']:.0f} steps/s); best validation objective {summary['best_val_objective']:.4f}; "
          f"policy: {out}/best.pt")


def cmd_demo(args) -> None:
    """The main job on a built-in default: evaluate every method on both data sets' test scenes."""
    import shutil
    import time
    from pathlib import Path

    from rllabel.data import data_root
    from rllabel.evaluation.harness import evaluate, format_table, parse_methods

    t_start = time.perf_counter()
    spent: dict[str, float] = {}
    from rllabel.resources import shipped_policy

    names = ["nba", "stu"] if data_root() is not None else ["synthetic-court", "synthetic-campus"]
    if data_root() is None:
        print("no public data found: the demo runs on rllabel's built-in synthetic scenes, whose numbers are not "
              "comparable with the paper's ('rllabel data download' fetches the real data)", file=sys.stderr)
    out = Path(args.out)
    check_out_dir(str(out))
    shutil.rmtree(out / "report", ignore_errors=True)  # each demo starts from a clean report (no stale images)
    for name in names:
        ds = _load(name)
        methods = "no,force-published,force"
        if not ds.synthetic and (data_root() / "authors_models").is_dir():  # the authors' trained policy
            methods += ",authors"
        shipped = shipped_policy("stu" if ds.kind == "campus" else "nba")
        if shipped.is_file():
            methods += f",rl={shipped}"
        print(f"== {name}: {methods}", file=sys.stderr)
        t0 = time.perf_counter()
        result = evaluate(ds, "test", parse_methods(methods), str(out / name), log=lambda s: print(s, file=sys.stderr))
        spent[f"evaluate {name}"] = time.perf_counter() - t0
        print(format_table(result))
    print(f"results in {out}/<dataset>/ (metrics.json, per_scene.csv, table.md, rollouts/)")
    from rllabel.evaluation.report import ReportOptions, build_report

    # The quick default measures pixel-accurate occlusion on 2 scenes per method; --full-report on all of them.
    opts = ReportOptions(seg_scenes=None if args.full_report else 2)
    report = build_report([str(out / name) for name in names], out / "report", options=opts,
                          log=lambda s: print(s, file=sys.stderr))
    print(f"report: {report['html']} (Markdown copy {report['markdown']}; built in {report['timings']['total_s']:.0f} s)")
    spent["report"] = report["timings"]["total_s"]
    total = time.perf_counter() - t_start
    print("time: " + ", ".join(f"{k} {v:.0f} s" for k, v in spent.items()) + f"; total {total:.0f} s", file=sys.stderr)


def cmd_report(args) -> None:
    """Evaluation folders (+ training logs) -> a self-contained HTML report folder with a Markdown copy."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from rllabel.evaluation.report import ReportOptions, build_report

    opts = ReportOptions(render=not args.no_render, render_scene=args.scene, strip_frames=args.strip_frames,
                         gif_frames=args.gif_frames, seg_frames=args.seg_frames, seg_scenes=args.seg_scenes,
                         heatmap_grid=args.heatmap_grid, progress=not args.no_progress)
    report = build_report(args.from_dirs, args.out, runs=args.runs or (), options=opts,
                          log=lambda s: print(s, file=sys.stderr))
    for note in report["notes"]:
        print(f"note: {note}", file=sys.stderr)
    ms = "; ".join(f"{k} {v:.0f} ms/frame" for k, v in report.get("render_ms_per_frame", {}).items())
    print(f"report: {report['html']} (Markdown copy {report['markdown']}; built in "
          f"{report['timings']['total_s']:.0f} s{'; ' + ms if ms else ''})")


def cmd_view(args) -> None:
    import signal
    import time

    check_bind(args.host, args.port)  # before the heavy imports: a bad port or host is told at once
    _register_experiments()
    from rllabel.data import data_root
    from rllabel.viewer import from_eval_dir, run_live, serve

    if args.source:
        playback = from_eval_dir(args.source, args.scene, args.methods)
        if args.dataset and playback.dataset and args.dataset != playback.dataset:
            raise RLLabelError(f"{args.source} evaluated {playback.dataset!r}, not {args.dataset!r}")
    else:
        ds = _load(args.dataset or "nba")
        print(f"running {args.methods or 'no,force'} on scene {args.scene if args.scene is not None else 'the first test scene'} ...",
              file=sys.stderr)
        playback = run_live(ds, args.scene, args.methods or "no,force")
    heatmap_source = None
    if any(t.checkpoint for t in playback.methods.values()) and playback.dataset:
        name = playback.dataset

        def heatmap_source():
            from rllabel.data import load_dataset

            return load_dataset(name)
    try:
        viewer = serve(playback, host=args.host, port=args.port, data_root=data_root(), heatmap_source=heatmap_source,
                       heatmap_grid=args.heatmap_grid)
    except OSError as err:
        raise RLLabelError(f"cannot serve on {args.host}:{args.port} ({err.strerror or err})") from None
    if viewer.port != args.port:
        print(f"port {args.port} is in use; serving on {viewer.port}", file=sys.stderr)
    print(f"rllabel view: {playback.dataset} scene {playback.scene}, methods {', '.join(playback.methods)}: "
          f"{viewer.url}  (Ctrl-C to stop)", flush=True)
    def _terminate(*_):  # SIGTERM stops the server as cleanly as Ctrl-C does
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
        print("rllabel view: stopped", file=sys.stderr, flush=True)


def check_bind(host: str, port: int) -> None:
    """Refuse a port or host that cannot be served, before anything is loaded (a bad one used to hang)."""
    import ipaddress
    import socket

    if not 1 <= int(port) <= 65535:
        raise RLLabelError(f"--port {port} is not a TCP port (1-65535)")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError, ValueError) as err:
        raise RLLabelError(f"--host {host!r} is not an address of this machine ({err})") from None
    addr = infos[0][4][0]
    try:
        with socket.socket(infos[0][0], socket.SOCK_STREAM) as probe:
            probe.bind((addr, 0))
    except OSError as err:
        raise RLLabelError(f"--host {host!r} cannot be bound here ({err.strerror or err})") from None
    ip = ipaddress.ip_address(addr.split("%")[0])
    if not ip.is_loopback:
        print(f"rllabel: warning: --host {host} makes the viewer reachable from the network, not just this machine",
              file=sys.stderr)


def check_out_dir(path: str, flag: str = "--out") -> None:
    """An output folder must be a folder (or not exist yet)."""
    from pathlib import Path

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise RLLabelError(f"{flag} {path} is a file, not a folder")


def cmd_heatmap(args) -> None:
    import numpy as np

    from rllabel.envs import config_for
    from rllabel.evaluation.heatmap import save_heatmap_png, value_heatmap

    ds = _load(args.dataset)
    hm = value_heatmap(args.checkpoint, ds, config_for(ds), args.scene, args.label, args.step, args.grid)
    np.save(args.out.rsplit(".", 1)[0] + ".npy", hm["values"])
    save_heatmap_png(hm, args.out)
    v = hm["values"]
    best = np.unravel_index(np.argmax(v), v.shape)
    print(f"value heatmap {v.shape[0]}x{v.shape[1]}: min {v.min():.4f} max {v.max():.4f} at action "
          f"({hm['axis'][best[1]]:+.2f}, {hm['axis'][best[0]]:+.2f}); wrote {args.out}")


def _data_parser(sub) -> None:
    data = sub.add_parser("data", help="inspect trajectory data sets")
    data_sub = data.add_subparsers(dest="data_command", required=True)
    stats = data_sub.add_parser("stats", help="Table 1 statistics of a data set's scenes")
    stats.add_argument("--dataset", default="nba", help="nba, stu, synthetic-court, synthetic-campus or a PATH")
    stats.add_argument("--json", action="store_true", help="print JSON (keys scenes, avg_max_objects, avg_speed, avg_distance)")
    stats.set_defaults(func=cmd_data_stats)
    dl = data_sub.add_parser("download", help="fetch the public data and the authors' policies (pinned, checksummed)")
    dl.add_argument("group", nargs="?", default="all", choices=["nba", "stu", "eth", "all"])
    dl.add_argument("--dir", default=None, help="target folder (default ~/.cache/rllabel, where rllabel looks)")
    dl.add_argument("--from", dest="source", default=None, metavar="DIR",
                    help="install from a local copy (a data folder or a clone) instead of the network")
    dl.set_defaults(func=cmd_data_download)


def _eval_parser(sub) -> None:
    ev = sub.add_parser("eval", help="evaluate placement methods (the paper's Table 2 and more)")
    ev.add_argument("--dataset", default="nba", help="nba, stu, synthetic-court, synthetic-campus or a PATH")
    ev.add_argument("--split", default="test", choices=["test", "val", "train", "all"])
    ev.add_argument("--methods", default="no,force-published,force",
                    help="comma-separated: no, force-published, force, lookahead[-wide][-oracle], lookahead-lean, "
                         "rl=CKPT, NAME=rl:CKPT, lookahead-rl=CKPT (the planner over a learned policy)")
    ev.add_argument("--out", default=None, help="folder for metrics.json, per_scene.csv, table.md, rollouts/")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--yaw", type=float, default=0.0, help="turn the viewer's head by YAW degrees (default: the authors' viewpoint)")
    ev.add_argument("--frame", default=None, choices=["view", "aim"],
                    help="the camera rllabel's learned policies observe through: 'view' (the viewer's head, the "
                         "authors') or 'aim' (level from the eye towards the scene, so a head turn changes nothing "
                         "they see); default: each policy's own. Baselines and the authors' policy read the screen")
    ev.add_argument("--suite", default=None, metavar="NAME",
                    help="run a committed suite instead of one data set: 'unseen' (scenes no training or selection "
                         "has seen; rllabel/evaluation/suites/unseen.toml) or a suite .toml file; --methods "
                         "defaults to no,force,authors,rl there")
    ev.add_argument("--part", default="test", help="with --suite: which part to run, test (default), val or all")
    ev.add_argument("--entries", default=None, metavar="NAME,...", help="with --suite: only these entries")
    ev.set_defaults(func=cmd_eval)


def _train_parser(sub) -> None:
    tr = sub.add_parser("train", help="train a placement policy with PPO from a recipe file",
                        description="Train from a recipe file (recipes/*.toml: task, data, model, PPO, phases). "
                                    "Without --recipe, the recipe of the shipped policy for --dataset.")
    tr.add_argument("--recipe", default=None, metavar="FILE",
                    help="recipe file or shipped recipe name (nba, stu, mlagents-nba, mlagents-stu)")
    tr.add_argument("--set", action="append", default=None, metavar="SECTION.KEY=VALUE",
                    help="override one recipe value (TOML syntax), e.g. --set ppo.lr=1e-4 --set model.embed=32")
    tr.add_argument("--dataset", default=None, help="nba, stu, synthetic-court, synthetic-campus or a PATH "
                                                    "(default: the recipe's)")
    tr.add_argument("--out", default=None, help="run folder (default runs/<recipe>-seed<S>)")
    tr.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR from its last checkpoint")
    tr.add_argument("--force", action="store_true", help="start over in an --out folder that holds a run")
    tr.add_argument("--seed", type=int, default=None, help="ppo.seed (default: the recipe's, 0)")
    tr.add_argument("--total-steps", type=int, default=None, help="ppo.total_steps: agent-decisions to train for")
    tr.add_argument("--threads", type=int, default=None, help="run.threads: torch threads (1 when runs share cores)")
    tr.add_argument("--device", default=None, choices=["cpu", "cuda", "auto"],
                    help="run.device: where the networks and PPO updates run (collection stays on the CPU)")
    tr.add_argument("--no-progress", action="store_true", help="no live progress bar (logs still written)")
    tr.set_defaults(func=cmd_train)


def _heatmap_parser(sub) -> None:
    hm = sub.add_parser("heatmap", help="the critic's value over a label's action space (paper Fig. 10)")
    hm.add_argument("--checkpoint", required=True)
    hm.add_argument("--dataset", default="nba")
    hm.add_argument("--scene", type=int, default=0)
    hm.add_argument("--label", type=int, default=0)
    hm.add_argument("--step", type=int, default=50, help="decision at which the grid of actions is tried")
    hm.add_argument("--grid", type=int, default=30)
    hm.add_argument("--out", default="heatmap.png", help="PNG path; the array is saved beside it as .npy")
    hm.set_defaults(func=cmd_heatmap)


def _heatmap_grid(text: str) -> int:
    """``--heatmap-grid``: a whole number from 2 to 100 (a grid of 100 x 100 is 10,000 copies of the scene)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 2 <= n <= 100:
        raise argparse.ArgumentTypeError(f"{n} is outside 2-100")
    return n


def _view_parser(sub) -> None:
    view = sub.add_parser("view", help="watch a scene's label layouts in the browser (viser)")
    view.add_argument("--dataset", default=None, help="nba (default), stu, synthetic-court, synthetic-campus or a PATH")
    view.add_argument("--scene", type=int, default=None, help="scene index (default: the first test scene)")
    view.add_argument("--methods", default=None,
                      help="no,force-published,force,rl=CKPT,NAME=rl:CKPT (default: no,force; with --from: all recorded)")
    view.add_argument("--from", dest="source", default=None, metavar="DIR", help="play the rollouts of rllabel eval --out DIR")
    view.add_argument("--host", default="127.0.0.1", help="interface to bind (default loopback only)")
    view.add_argument("--port", type=int, default=8080)
    view.add_argument("--heatmap-grid", type=_heatmap_grid, default=30, metavar="N",
                      help="actions per side of the value heatmap (default 30; its cost grows with N x N)")
    view.set_defaults(func=cmd_view)


def _demo_parser(sub) -> None:
    demo = sub.add_parser("demo", help="evaluate every method on both data sets' test scenes")
    demo.add_argument("--out", default="results/demo")
    demo.add_argument("--full-report", action="store_true",
                      help="segmentation renders on every test scene (default: the first 2, a quicker report)")
    demo.set_defaults(func=cmd_demo)


def _report_parser(sub) -> None:
    rep = sub.add_parser("report", help="HTML + Markdown report of evaluation folders (and training logs)")
    rep.add_argument("--from", dest="from_dirs", nargs="+", required=True, metavar="DIR",
                     help="folders written by 'rllabel eval --out DIR', one per data set")
    rep.add_argument("--out", default="results/report", metavar="REPORT_DIR",
                     help="report folder: index.html, report.md, report.json, img/")
    rep.add_argument("--runs", nargs="+", default=None, metavar="RUNDIR", help="training run folders holding progress.csv")
    rep.add_argument("--scene", type=int, default=0, help="which evaluated scene (position in the list) gets frames and clips")
    rep.add_argument("--strip-frames", type=int, default=6)
    rep.add_argument("--gif-frames", type=int, default=40)
    rep.add_argument("--seg-frames", type=int, default=24, help="segmentation-measured frames per scene and method")
    rep.add_argument("--seg-scenes", type=int, default=None, help="measure only the first N scenes (default: all)")
    rep.add_argument("--heatmap-grid", type=int, default=15)
    rep.add_argument("--no-render", action="store_true", help="tables and plots only")
    rep.add_argument("--no-progress", action="store_true")
    rep.set_defaults(func=cmd_report)


def _bench_parser(sub) -> None:
    bench = sub.add_parser("bench", help="measure speed")
    bench.add_argument("what", choices=["env", "policy", "train", "all"],
                       help="all: env, policy and train one after another, into one --json file")
    bench.add_argument("--dataset", default="nba")
    bench.add_argument("--num-envs", type=int, default=512, help="scenes stepped in one batch")
    bench.add_argument("--decisions", type=int, default=100, help="decisions to time")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--labels", default=None, help="comma-separated label counts to sweep")
    bench.add_argument("--json", default=None, help="also write the result to this JSON file")
    bench.add_argument("--workers", default=None, help="bench train: comma-separated collector process counts (1,2)")
    bench.add_argument("--iterations", type=int, default=4, help="bench train: PPO iterations per setting")
    bench.add_argument("--checkpoint", default=None, help="bench policy: the policy to time (default policies/nba.pt or a random actor)")
    bench.add_argument("--embed", type=int, default=64, help="bench train: embedding width (default: the shipped 64)")
    bench.add_argument("--hidden", type=int, default=128, help="bench train: MLP width (default: the shipped 128)")
    bench.add_argument("--minibatch", type=int, default=256,
                       help="bench train: agent-steps per PPO gradient step (default: the shipped recipe's 256)")
    bench.add_argument("--device", default="cpu", choices=["cpu", "cuda", "auto"],
                       help="bench train: where the networks and PPO updates run (auto: cuda when available)")
    bench.add_argument("--threads", type=int, default=None,
                       help="bench train: torch threads for the runs and the update's yardstick (default: the trainer's)")
    bench.set_defaults(func=cmd_bench)


def _export_parser(sub) -> None:
    ex = sub.add_parser("export", help="export a policy checkpoint to one ONNX file for rllabel.runtime")
    ex.add_argument("--checkpoint", required=True, help="policy checkpoint (.pt) written by rllabel train")
    ex.add_argument("--out", required=True, help="ONNX file to write, e.g. policy.onnx")
    ex.add_argument("--dataset", default=None, choices=["nba", "stu"],
                    help="task settings to store (default: from the checkpoint's training data set)")
    ex.set_defaults(func=cmd_export)


def build_parser() -> argparse.ArgumentParser:
    """The ``rllabel`` parser: one sub-parser per user task, each built by its own function."""
    p = argparse.ArgumentParser(prog="rllabel", description="AR label placement for moving objects with deep RL.")
    sub = p.add_subparsers(dest="command", required=True)
    for add in (_data_parser, _eval_parser, _train_parser, _heatmap_parser, _view_parser, _demo_parser, _report_parser, _bench_parser, _export_parser):
        add(sub)
    return p


def _register_experiments() -> None:
    """Register the planners and the distillation with the core (heavy: torch, MuJoCo), for commands that run
    methods; ``--help`` and argument errors never import them."""
    import rllabel.experiments.register  # noqa: F401


LIGHT_COMMANDS = ("cmd_data_stats", "cmd_data_download", "cmd_export", "cmd_view", "cmd_train")
"""Commands that run no placement method (or register them themselves after their quick checks)."""


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.func.__name__ not in LIGHT_COMMANDS:
            _register_experiments()
        args.func(args)
    except RLLabelError as err:
        print(f"rllabel: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rllabel: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
