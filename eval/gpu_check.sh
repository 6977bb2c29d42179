#!/usr/bin/env bash
# The device check of rllabel's PPO updates, in one run of under 4 minutes on a machine with a CUDA GPU,
# 16 cores and its own PyTorch (any recent version: the script uses the torch it finds), without network.
#
#   bash eval/gpu_wheels.sh                                 # here, first: the other dependencies into wheelhouse/
#   bash eval/gpu_check.sh                                  # there, from the repository root (wheelhouse/ beside it)
#   PY=.venv/bin/python DEVICE=cpu bash eval/gpu_check.sh   # the same steps on a CPU machine (no install)
#
# Steps: (1) report torch and the GPU; (2) install rllabel's other dependencies from wheelhouse/ (never torch)
# and rllabel itself with --no-deps, unless this Python already has them; (3) the device tests
# (tests/training/test_device.py, `pytest -m device`: a tiny bench train and the update's yardstick on cpu
# and on cuda); (4) `rllabel bench train --device $DEVICE` at 64/128 (shipped) and 128/256 (the authors'
# width), each over WORKERS collector processes: label-decisions/s, where the time goes (collection /
# GAE / PPO updates) and the PPO minibatch step's update_flops_over_matmul. Each step has its own time limit.
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-python3}
DEVICE=${DEVICE:-cuda}
WORKERS=${WORKERS:-1,8}
ITERATIONS=${ITERATIONS:-2}
WIDTHS=${WIDTHS:-"64/128 128/256"}
WHEELHOUSE=${WHEELHOUSE:-wheelhouse}
export MUJOCO_GL=${MUJOCO_GL:-egl}
status=0
step() { echo; echo "== $1 (t = ${SECONDS} s)"; }

step "torch and the device"
"$PY" - "$DEVICE" <<'EOF' || exit 2
import os, sys
import torch
want = sys.argv[1]
print(f"python {sys.version.split()[0]}  torch {torch.__version__}  cuda {torch.version.cuda}  "
      f"cores {os.cpu_count()}  cuda available {torch.cuda.is_available()}")
if torch.cuda.is_available():
    p = torch.cuda.get_device_properties(0)
    print(f"gpu: {p.name}, {p.total_memory / 2**30:.0f} GiB")
if want == "cuda" and not torch.cuda.is_available():
    sys.exit("gpu_check: DEVICE=cuda but this torch sees no CUDA device (DEVICE=cpu runs the CPU steps)")
EOF

step "dependencies"
if "$PY" -c "import torchrl, tensordict, mujoco, rllabel.bench" 2>/dev/null; then
  echo "this Python has rllabel and its dependencies: nothing installed"
else
  ls "$WHEELHOUSE"/*.whl >/dev/null 2>&1 || { echo "gpu_check: no wheels in $WHEELHOUSE/: run eval/gpu_wheels.sh first" >&2; exit 2; }
  wheels=$(ls "$WHEELHOUSE"/*.whl | grep -v -E '/(torch|setuptools)-')
  # The remote's numpy stays when it is new enough: its torch was built against it.
  if "$PY" -c "import numpy, sys; sys.exit(int(tuple(map(int, numpy.__version__.split('.')[:2])) < (1, 26)))" 2>/dev/null; then
    wheels=$(echo "$wheels" | grep -v '/numpy-')
  fi
  timeout 120 "$PY" -m pip install --quiet --no-index --no-deps --find-links "$WHEELHOUSE" $wheels || exit 2
  if ! timeout 60 "$PY" -m pip install --quiet --no-index --no-deps --find-links "$WHEELHOUSE" -e .; then
    echo "rllabel's editable install failed: using it from the source tree (PYTHONPATH)"
    export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
  fi
  "$PY" -c "import torchrl, rllabel.bench; print('installed: torchrl', torchrl.__version__)" || exit 2
fi

step "device tests (pytest -m device)"
timeout -k 10 120 "$PY" -m pytest -q -rs -p no:cacheprovider -m device tests/training/test_device.py || status=1

DATASET=${DATASET:-nba}
if [ "$DATASET" = nba ] && ! "$PY" -c "import sys; from rllabel.data import data_root; sys.exit(data_root() is None)" 2>/dev/null; then
  echo "no public data here: bench train runs on the built-in synthetic court scenes"
  DATASET=synthetic-court
fi
for width in $WIDTHS; do
  step "bench train --device $DEVICE --embed ${width%/*} --hidden ${width#*/} --workers $WORKERS ($DATASET)"
  timeout -k 10 110 "$PY" -m rllabel.cli bench train --dataset "$DATASET" --device "$DEVICE" --workers "$WORKERS" \
    --iterations "$ITERATIONS" --embed "${width%/*}" --hidden "${width#*/}" || status=1
done
step "done, status $status"
exit $status
