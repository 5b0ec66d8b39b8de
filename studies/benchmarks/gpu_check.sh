#!/bin/bash
# The prepared device check of the CUDA driver (docs/gpu.md), about 8 minutes on one NVIDIA GPU: correctness
# against the CPU driver, dry throughput at 20 000 … 1 280 000 grains, the full-size quarter cell for one
# simulated second; one JSON file, $OUT/gpu-check.json (or the folder given as the first argument).
# Needs numba-cuda and the 20 000-grain bench packing in studies/benchmarks/out/ (wetdem bench makes it).
# Wheels of missing packages in .whl/ (netCDF4, tomli-w, ...) are installed first, without a network.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-${OUT:-studies/benchmarks/out}}"
mkdir -p "$out"
if compgen -G ".whl/*.whl" > /dev/null; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .whl/*.whl
    export PYTHONPATH=/tmp/site
fi
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
python3 studies/benchmarks/gpu_check.py "$out/gpu-check.json" 2>&1 | tee "$out/gpu-check.log"
