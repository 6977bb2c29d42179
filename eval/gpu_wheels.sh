#!/usr/bin/env bash
# Download here the wheels that eval/gpu_check.sh installs on a GPU machine that has its own PyTorch and no
# network: rllabel's dependencies for the device tests and `rllabel bench train`, without torch.
#
#   bash eval/gpu_wheels.sh            # into wheelhouse/, for CPython 3.11 on x86_64 Linux
#   PYVER=3.12 bash eval/gpu_wheels.sh # for the remote's Python version (python3 -c 'import sys; print(sys.version[:4])')
#
# Which wheels: the dependency closure of SEEDS as installed in this checkout's .venv, each pinned at the
# version tested here, minus torch and what torch brings itself (the remote keeps its own). Only these are
# fetched (not every dependency in pyproject.toml) so that the folder stays small enough to travel with the
# working tree (the device runner carries at most 64 MiB); the browser, viewer and report stacks are left out.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
PYVER=${PYVER:-3.11}
OUT=${WHEELHOUSE:-wheelhouse}
SEEDS=${SEEDS:-"numpy mujoco tensordict torchrl tqdm threadpoolctl pytest"}
test -x "$PY" || { echo "gpu_wheels: $PY not found: run 'make venv' first" >&2; exit 2; }

# The closure, read from the installed packages' metadata (no resolver run against the registry).
REQS=$("$PY" - $SEEDS <<'EOF'
import re, sys
from importlib import metadata as md

SKIP = {"torch", "triton", "sympy", "mpmath", "networkx", "jinja2", "markupsafe", "fsspec", "filelock",
        "typing-extensions", "setuptools", "rllabel"}  # torch's own (the remote has them with its torch)
norm = lambda n: re.sub(r"[-_.]+", "-", n).lower()
todo, seen = [norm(s) for s in sys.argv[1:]], {}
while todo:
    name = todo.pop()
    if name in seen or name in SKIP or name.startswith("nvidia-"):
        continue
    try:
        dist = md.distribution(name)
    except md.PackageNotFoundError:
        continue  # an optional or platform-specific requirement not installed here
    seen[name] = dist.version
    for req in dist.requires or []:
        if "extra ==" in req:
            continue
        marker = req.split(";", 1)[1] if ";" in req else ""
        if "python_version" in marker or "sys_platform" in marker:
            try:
                from packaging.markers import Marker
                if not Marker(marker).evaluate():
                    continue
            except Exception:
                pass
        todo.append(norm(re.split(r"[ ;<>=!~\[(]", req, 1)[0]))
print(" ".join(f"{n}=={v}" for n, v in sorted(seen.items())))
EOF
)
mkdir -p "$OUT"
echo "gpu_wheels: $(echo $REQS | wc -w) packages for Python $PYVER into $OUT/: $REQS"
PLATFORMS="--platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --platform linux_x86_64 --platform any"
quiet() { grep -v "is ignored: it is neither a file nor a directory" >&2 || true; }  # this machine's pip config
for req in $REQS; do
  # Binary wheels for the remote's interpreter; a package published only as source is built here (pure Python).
  "$PY" -m pip download --quiet --no-deps --only-binary=:all: --python-version "$PYVER" $PLATFORMS -d "$OUT" "$req" \
    2> >(quiet) || "$PY" -m pip wheel --quiet --no-deps -w "$OUT" "$req" 2> >(quiet)
done
# The build backend rllabel's own install needs (pyproject's build-system), for an install without a registry.
"$PY" -m pip download --quiet --no-deps --only-binary=:all: -d "$OUT" "setuptools>=77" 2> >(quiet)
du -sh "$OUT" | awk '{print "gpu_wheels: " $1 " in " $2 "/ (the device runner carries up to 64 MiB)"}'
