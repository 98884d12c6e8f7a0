#!/usr/bin/env bash
# One GPU session on the lent machine (see README, "GPU"): CUDA tests, benchmark table, beam runs.
set -u
OUT=${OUT:-out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
WARPSPH_TEST_DEVICES=cuda:0 python3 -m pytest -q -k cuda tests 2>&1 | tail -5 | tee "$OUT/pytest_cuda.txt"
python3 tools/bench_beam.py --device cuda:0 --resolutions 10 20 40 --steps 2000 --schemes all --json "$OUT/bench_gpu.json" 2>&1 | tee "$OUT/bench_gpu.txt"
python3 tools/bench_beam.py --device cuda:0 --resolutions 10 20 40 --steps 2000 --schemes delta --no-graph --json "$OUT/bench_gpu_nograph.json" 2>&1 | tee "$OUT/bench_gpu_nograph.txt"
for r in 10 20 40; do
  python3 -m warpsph.cli run cases/beam.toml --device cuda:0 --set geometry.resolution=$r --set time.end=0.0155 \
    --set time.progress_interval=30 --set time.snapshot_interval=0.0 --out "$OUT/beam_delta_r$r.h5" 2>&1 | tail -1
done
