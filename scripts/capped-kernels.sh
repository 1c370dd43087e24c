#!/usr/bin/env bash
# Run a command with every run-time-dispatched kernel capped at AVX (no FMA, no AVX2, no
# AVX-512), so that its float rounding is another processor's than this machine's: numpy's own
# kernels, OpenBLAS's, torch's oneDNN, MKL where present, Mesa's llvmpipe and Warp's CPU code.
# .ci/run runs the processor-sensitive tests (pytest -m rounding) under it; docs/testing.md says
# what each of these moved when measured.
#   bash scripts/capped-kernels.sh .venv/bin/python -m pytest -m rounding
set -euo pipefail
export NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
export OPENBLAS_CORETYPE=Sandybridge
export ONEDNN_MAX_CPU_ISA=AVX
export MKL_ENABLE_INSTRUCTIONS=AVX
export LP_NATIVE_VECTOR_WIDTH=128
export DARKDRAWER_WARP_CPU_FLAGS=""   # a generic x86-64 target instead of -march=native
exec "$@"
