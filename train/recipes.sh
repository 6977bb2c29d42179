#!/usr/bin/env bash
# The exact commands behind the shipped policies (policies/nba.pt, policies/stu.pt).
# Each run writes runs/<dataset>-seed<S>/ (progress.csv, tb/, checkpoint.pt, best.pt, summary.json);
# the shipped file is that run's best.pt (best on the validation scenes).
set -euo pipefail
cd "$(dirname "$0")/.."
SEED=${SEED:-0}
COMMON="--num-envs 64 --horizon 32 --minibatch 2048 --warm-start 1500 --embed 64 --hidden 128 --eval-every 5 --no-progress"
case "${1:-all}" in
  nba) .venv/bin/rllabel train --dataset nba --seed "$SEED" --out "runs/nba-seed$SEED" --total-steps 3000000 $COMMON ;;
  stu) .venv/bin/rllabel train --dataset stu --seed "$SEED" --out "runs/stu-seed$SEED" --total-steps 3000000 $COMMON ;;
  all) "$0" nba && "$0" stu ;;
esac
