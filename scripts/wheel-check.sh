#!/usr/bin/env bash
# The wheel as a user gets it: `python -m build` (an sdist, then the wheel built from it), the
# wheel installed into a clean venv in a temporary folder, and darkdrawer run from outside the
# checkout (--version, show, a small generate, retrieve with the oracle) on the built-in objects.
# PYTHON: the interpreter with `build` and setuptools (default .venv/bin/python, as `make test`
# leaves it); the clean venv is made from python3. Keeps the folder with KEEP=1.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
PYTHON=${PYTHON:-$ROOT/.venv/bin/python}
TMP=$(mktemp -d "${TMPDIR:-/tmp}/darkdrawer-wheel.XXXXXX")
[ "${KEEP:-0}" = 1 ] || trap 'rm -rf "$TMP"' EXIT
start=$SECONDS
step() { echo "wheel-check [$((SECONDS - start)) s]: $*"; }

quiet() { "$@" >"$TMP/log" 2>&1 || { cat "$TMP/log"; exit 1; }; }  # its output on failure

step "building the sdist and the wheel from the checkout's tracked files"
mkdir "$TMP/src"  # a copy: the build writes *.egg-info and build/ beside the sources
git ls-files -z | tar --null -T - -cf - | tar -xf - -C "$TMP/src"
quiet "$PYTHON" -m build --no-isolation --outdir "$TMP/dist" "$TMP/src"
wheels=("$TMP"/dist/darkdrawer-*.whl)
[ ${#wheels[@]} -eq 1 ] || { echo "expected one wheel, found: ${wheels[*]}"; exit 1; }
WHEEL=${wheels[0]}
VERSION=$(basename "$WHEEL" | cut -d- -f2)
step "built $(basename "$WHEEL")"

# every file of the package in the checkout is in the wheel (data files included), and the
# wheel's version is the package's __version__, its one source
"$PYTHON" - "$WHEEL" "$VERSION" <<'PY'
import re, subprocess, sys, zipfile
wheel, version = sys.argv[1:]
names = set(zipfile.ZipFile(wheel).namelist())
tracked = subprocess.run(["git", "ls-files", "src/darkdrawer"], capture_output=True, text=True,
                         check=True).stdout.split()
missing = [p for p in tracked if p.removeprefix("src/") not in names]
assert not missing, f"files of the package missing from the wheel: {missing}"
source = open("src/darkdrawer/__init__.py").read()
declared = re.search(r'^__version__ = "([^"]+)"$', source, re.M).group(1)
assert version == declared, f"the wheel's version {version} is not __version__ {declared}"
print(f"wheel-check: {len(tracked)} package files in the wheel, version {version}")
PY

step "a clean venv: torch (the pinned CPU build) first, then the wheel"
python3 -m venv "$TMP/venv"
VPY=$TMP/venv/bin/python
quiet "$VPY" -m pip install --upgrade pip
quiet "$VPY" -m pip install "torch==2.13.0"
quiet "$VPY" -m pip install "$WHEEL"
DD=$TMP/venv/bin/darkdrawer

mkdir "$TMP/work"
cd "$TMP/work"  # outside the checkout: only the installed wheel can be imported
unset PYTHONPATH
where=$("$VPY" -c "import darkdrawer; print(darkdrawer.__file__)")
case $where in
  "$TMP"/venv/*) ;;
  *) echo "darkdrawer was imported from $where, not from the wheel"; exit 1 ;;
esac

step "darkdrawer --version"
got=$("$DD" --version)
[ "$got" = "$VERSION" ] || { echo "darkdrawer --version says $got, the wheel is $VERSION"; exit 1; }

step "darkdrawer show --object mug"
"$DD" show --object mug --out show >/dev/null
[ -n "$(ls -A show)" ] || { echo "show wrote nothing"; exit 1; }

step "darkdrawer generate (1 episode per object, 60 steps)"
"$DD" generate --episodes-per-object 1 --steps 60 --workers 2 --out small.zarr
"$DD" inspect small.zarr >/dev/null

step "darkdrawer retrieve --mode free --trials 2 (the shipped model, no training)"
"$DD" models >/dev/null
"$DD" retrieve --mode free --trials 2 --workers 2 --json >retrieve.json
"$VPY" -c "import json; r = json.load(open('retrieve.json')); assert len(r['decisions']) == 2, r
assert r['identifier']['shipped'] == 'joint-sequence-free-felt', r['identifier']"

step "passed: $(basename "$WHEEL") installs and runs in a clean venv"
