# darkdrawer: `make demo` and `make test` do all set-up themselves on a fresh machine.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= runs/demo

.PHONY: demo test test-heavy test-rounding docs bench clean

# The venv: torch is installed first, pinned, so that the project's own torch range is met by
# the local CPU build instead of a multi-GB CUDA download.
$(STAMP): pyproject.toml
	@command -v python3 >/dev/null || { echo "python3 (>=3.11) is required"; exit 1; }
	@test -x $(PY) || python3 -m venv $(VENV)
	@bash scripts/ensure-gl.sh
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "torch==2.13.0"
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $(STAMP)

DD := $(VENV)/bin/darkdrawer

# The drawer runs the shipped models (`darkdrawer models`), the best of each mode; the free
# drawer, the headline, on the README's 200 drawers (its command), so that its rate is the
# README's; the clamped one on 10.
demo: $(STAMP)
	$(DD) show --object mug --out $(OUT)/show
	$(DD) probe --episodes 20
	$(DD) reproduce --quick --out $(OUT)/quick
	$(DD) retrieve --mode clamped --p 3 --trials 10 --video-success $(OUT)/clamped-success.mp4 --video-failures $(OUT)/clamped-failures
	$(DD) retrieve --mode free --p 3 --trials 200 --video-success $(OUT)/free-success.mp4 --video-failures $(OUT)/free-failures
	@echo
	@echo "darkdrawer demo: what it made, in $(OUT)/"
	@echo "  an episode in pictures:   $(OUT)/show/ (scene.png, image.png, touch.png, routine.mp4)"
	@echo "  the paper's tables (quick profile): $(OUT)/quick/report.md"
	@echo "  the drawer at p = 3 with the shipped models, clamped (10 drawers) and free (the README's 200):"
	@echo "    a success: $(OUT)/clamped-success.mp4, $(OUT)/free-success.mp4"
	@echo "    the first failure of each cause: $(OUT)/clamped-failures/, $(OUT)/free-failures/"

test: $(STAMP)
	$(VENV)/bin/ruff check .
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site
	$(VENV)/bin/python -m pytest

# The few end-to-end checks too slow for `make test` (MuJoCo Warp's kernels, Ray's failures):
# .ci/run runs them after it; docs/testing.md names each.
test-heavy: $(STAMP)
	$(VENV)/bin/python -m pytest -m heavy

# The tests whose figures follow the processor's rounding, under kernels capped at AVX: a pin
# that holds on one processor only fails here, not on a user's machine.
test-rounding: $(STAMP)
	bash scripts/capped-kernels.sh $(VENV)/bin/python -m pytest -m rounding

# The manual (docs/, mkdocs.yml) served with live reload at http://127.0.0.1:8000.
docs: $(STAMP)
	$(VENV)/bin/mkdocs serve

bench: $(STAMP)
	$(DD) bench

clean:
	rm -rf $(VENV) runs site .pytest_cache
