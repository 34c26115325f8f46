#!/usr/bin/env bash
# The device check of issue 44, run once by a session that has a GPU (about 6-8 minutes on an H100):
#
#     bash benchmarks/gpu_check.sh [OUT]        # OUT defaults to benchmarks/results/gpu
#
# 1. pytest -m cuda: every learner trains on CUDA, a GPU checkpoint resumes on a CPU, the CUDA-graph
#    update equals the eager one on the same batches (tests/train/test_device.py);
# 2. benchmarks/update_throughput.py --device cuda --compile at small and paper walker sizes: eager,
#    compiled (CUDA graphs), the plain floors and the matmuls alone, with peak GPU memory;
# 3. benchmarks/device_compare.py: the first updates on the CPU, on CUDA and as CUDA graphs, same batches;
# 4. benchmarks/walker_device_run.py: a short paper-size walker run of the recipe on CUDA and on the CPU;
# 5. benchmarks/seed_packing.py --device cuda at paper walker sizes: k = 1, 5, 10 seeds' updates packed
#    (train/packing.py) against the k separate updates;
# 6. benchmarks/gpu_targets.py: the targets (targets.json), those not measured with met: null.
#
# Everything goes to OUT, with the card's name in gpu.txt. Without CUDA it stops at once, exit status 3.
# PYTHON (default: python) is the interpreter of a CUDA build of torch with this project installed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
OUT=${1:-benchmarks/results/gpu}
export MUJOCO_GL=disable RL_WARNINGS=False PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"

"$PY" -c '
import sys, torch
if not torch.cuda.is_available():
    sys.exit(f"gpu_check.sh needs CUDA: torch {torch.__version__} sees no GPU (torch.cuda.is_available() is False). "
             "Fix: run it on a machine with an NVIDIA GPU and a CUDA build of torch (README, On a GPU).")
' || exit 3

mkdir -p "$OUT"
"$PY" -c 'import torch; print(torch.cuda.get_device_name(), "torch", torch.__version__, "CUDA", torch.version.cuda)' \
    | tee "$OUT/gpu.txt"
step() { echo "== $1 ($(date +%T))"; }

step "1/6 pytest -m cuda"
"$PY" -m pytest -q -p no:cacheprovider -n 0 -m cuda tests/train/test_device.py 2>&1 | tee "$OUT/pytest_cuda.txt"
step "2/6 update throughput"
"$PY" benchmarks/update_throughput.py --device cuda --compile --rounds 5 --cases small paper_walker --out "$OUT"
step "3/6 first updates: CPU, CUDA, CUDA graph"
"$PY" benchmarks/device_compare.py --updates 10 --out "$OUT"
step "4/6 walker runs"
"$PY" benchmarks/walker_device_run.py --out "$OUT"
step "5/6 packed seeds"
for k in 1 5 10; do
    "$PY" benchmarks/seed_packing.py --device cuda --cases paper_walker --seeds "$k" --rounds 5 --out "$OUT"
done
step "6/6 targets"
"$PY" benchmarks/gpu_targets.py --results "$OUT"
step "done: $OUT"
