#!/usr/bin/env bash
# GPU session on the lent machine (see README, "GPU"), in phases that each fit one call:
#   tools/gpu_session.sh tests   CUDA-parametrised tests
#   tools/gpu_session.sh bench   issue-7 benchmark (skin list, lanes 1/8/32, rebuild-every-evaluation rows)
#   tools/gpu_session.sh accuracy  beam accuracy rows with the ghost clamp (resumable table)
set -u
OUT=${OUT:-out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
case "${1:-tests}" in
tests)
  WARPSPH_TEST_DEVICES=cuda:0 python3 -m pytest -q -k cuda tests 2>&1 | tail -15 | tee "$OUT/pytest_cuda.txt" ;;
bench)
  python3 tools/bench.py --device cuda:0 --beam 10 20 40 --sizes 10000 1000000 --full-sizes 4000000 \
    --lanes 1 8 32 --target-s 0.4 --budget-s 330 --json "$OUT/bench_gpu.json" 2>&1 | tee "$OUT/bench_gpu.txt"
  python3 tools/bench.py --device cuda:0 --beam 20 --sizes 1000000 --schemes delta riemann_sigma+test1 --skin 0 \
    --target-s 0.4 --budget-s 120 --json "$OUT/bench_gpu_skin0.json" 2>&1 | tee "$OUT/bench_gpu_skin0.txt" ;;
accuracy)
  python3 tools/beam_accuracy.py --device cuda:0 --clamp ghosts --resolutions 10 20 40 \
    --variants delta:quadratic,consistent riemann_p+pu:quadratic,consistent riemann_sigma+test1:linear,consistent \
    --table "$OUT/beam_accuracy_ghosts.jsonl" --runs /tmp/accuracy_runs 2>&1 | tee "$OUT/beam_accuracy_ghosts.txt" ;;
esac
