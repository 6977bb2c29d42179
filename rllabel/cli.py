"""The ``rllabel`` command line: one subcommand per user task.

Every failure a user can cause surfaces as :class:`~rllabel.errors.RLLabelError`; ``main`` prints it as
one line on stderr and exits with status 2, never a traceback (CONTRACTS.md).
"""

from __future__ import annotations

import argparse
import json
import sys

from rllabel.errors import RLLabelError


def _load(spec: str):
    from rllabel.data import load_dataset

    ds = load_dataset(spec)
    if ds.notice:
        print(ds.notice, file=sys.stderr)
    return ds


def cmd_data_stats(args) -> None:
    from rllabel.data import format_table1, scene_stats

    ds = _load(args.dataset)
    stats = scene_stats(ds.scenes)
    if args.json:
        print(json.dumps(stats))
    else:
        print(format_table1(stats, ds.name))


def cmd_bench(args) -> None:
    from rllabel import bench

    if args.what == "env":
        ds = _load(args.dataset)
        result = bench.bench_env(ds, num_envs=args.num_envs, decisions=args.decisions, seed=args.seed)
        bench.write_json(result, args.json)
        print(bench.format_env(result))
    else:
        raise RLLabelError(f"'rllabel bench {args.what}' is not available yet; try 'rllabel bench env'")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rllabel", description="AR label placement for moving objects with deep RL.")
    sub = p.add_subparsers(dest="command", required=True)

    data = sub.add_parser("data", help="inspect trajectory data sets")
    data_sub = data.add_subparsers(dest="data_command", required=True)
    stats = data_sub.add_parser("stats", help="Table 1 statistics of a data set's scenes")
    stats.add_argument("--dataset", default="nba", help="nba, stu, synthetic-court, synthetic-campus or a PATH")
    stats.add_argument("--json", action="store_true", help="print JSON (keys scenes, avg_max_objects, avg_speed, avg_distance)")
    stats.set_defaults(func=cmd_data_stats)

    bench = sub.add_parser("bench", help="measure speed")
    bench.add_argument("what", choices=["env", "policy", "train"])
    bench.add_argument("--dataset", default="nba")
    bench.add_argument("--num-envs", type=int, default=256, help="scenes stepped in one batch")
    bench.add_argument("--decisions", type=int, default=100, help="decisions to time")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--labels", default=None, help="comma-separated label counts to sweep")
    bench.add_argument("--json", default=None, help="also write the result to this JSON file")
    bench.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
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
