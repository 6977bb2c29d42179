"""The mean of a recipe's seeds against force and the authors' policy, with paired per-scene intervals.

    python eval/seed_mean.py SEED [SEED ...] [--entries NAME,...] [--out FILE.md]

Each SEED is FOLDER:METHOD: an ``rllabel eval`` folder or an ``rllabel eval --suite`` folder, and the name the
seed's checkpoint was scored under there (``mix`` for ``--methods ...,mix=rl:runs/X/best.pt``). The rivals come
from the same folders (run them beside the seed, e.g. ``--methods force,authors,mix=rl:CKPT``); every folder that
scores a rival must give it the same per-scene numbers. Prints (and writes with --out) one row per entry: each
seed's OCC / INT / DIST, their mean, and the mean minus each rival with its paired 95 % t-interval over scenes.
With one SEED it is that method's own paired comparison (any method scored beside the rivals, not only a seed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rllabel.errors import RLLabelError
from rllabel.evaluation.seeds import Seed, format_seed_mean, seed_mean


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("seeds", nargs="+", metavar="FOLDER:METHOD")
    parser.add_argument("--entries", help="comma-separated suite entries (default: every entry all folders share)")
    parser.add_argument("--out", help="also write the table to this Markdown file")
    args = parser.parse_args(argv)
    try:
        seeds = [Seed.parse(s) for s in args.seeds]
        text = format_seed_mean(seed_mean(seeds, args.entries.split(",") if args.entries else None), seeds)
    except RLLabelError as err:
        print(f"seed_mean: {err}", file=sys.stderr)
        return 2
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
