# darkdrawer: `make demo` and `make test` do all set-up themselves on a fresh machine.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= runs/demo

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	@command -v python3 >/dev/null || { echo "python3 (>=3.11) is required"; exit 1; }
	@test -x $(PY) || python3 -m venv $(VENV)
	@bash scripts/ensure-gl.sh
	$(PY) -m pip install --quiet --upgrade pip
	# torch first, pinned, so the project's range is met by the local CPU build (no CUDA download)
	$(PY) -m pip install --quiet "torch==2.13.0"
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/darkdrawer show --object mug --out $(OUT)/show
	$(VENV)/bin/darkdrawer probe --episodes 20

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/python -m pytest

bench: $(STAMP)
	$(VENV)/bin/darkdrawer bench

clean:
	rm -rf $(VENV) runs .pytest_cache
