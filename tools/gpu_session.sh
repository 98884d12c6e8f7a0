#!/usr/bin/env bash
# One GPU session on the lent machine (see README, "GPU"): CUDA tests, the issue-7 benchmark,
# and the beam accuracy rows that need a GPU (resumable table).
set -u
OUT=${OUT:-out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
WARPSPH_TEST_DEVICES=cuda:0 python3 -m pytest -q -k cuda tests 2>&1 | tail -5 | tee "$OUT/pytest_cuda.txt"
python3 tools/bench.py --device cuda:0 --json "$OUT/bench_gpu.json" 2>&1 | tee "$OUT/bench_gpu.txt"
python3 tools/beam_accuracy.py --device cuda:0 --clamp ghosts --resolutions 10 20 40 \
  --variants delta:quadratic,consistent riemann_p+pu:quadratic,consistent riemann_sigma+test1:linear,consistent \
  --table "$OUT/beam_accuracy_ghosts.jsonl" --runs /tmp/accuracy_runs 2>&1 | tee "$OUT/beam_accuracy_ghosts.txt"
