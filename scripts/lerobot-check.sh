#!/usr/bin/env bash
# LeRobot's own loader over our recordings and exports: a venv with LeRobot's dataset code
# (lerobot-dataset, the standalone LeRobotDataset of lerobot 0.4.4), the torch and torchvision
# it imports, and darkdrawer from this checkout; then tests/test_lerobot.py there, whose last
# test loads a recording and an export with LeRobotDataset. Not part of `make test`: the only
# torchvision this machine's registry serves that loads is a CUDA build (torch 2.14.1+cu130,
# about 6 GB installed), beside our pinned CPU torch 2.13. VENV: the venv (kept; default
# /tmp/darkdrawer-lerobot).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-/tmp/darkdrawer-lerobot}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
PIP="$VENV/bin/python -m pip install --quiet"
$PIP "torch==2.14.1" "torchvision==0.29.1" "lerobot-dataset==0.4.4"
# darkdrawer's own dependencies but torch (its range stops at the pinned 2.13)
deps=$("$VENV/bin/python" - <<'PY'
import tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
print(" ".join(d for d in project["dependencies"] + project["optional-dependencies"]["lerobot"]
               if not d.startswith(("torch", "lerobot-dataset"))))
PY
)
# shellcheck disable=SC2086
$PIP $deps pytest pytest-xdist
$PIP --no-deps -e .
"$VENV/bin/python" -m pytest -n 0 -rs tests/test_lerobot.py
