#!/usr/bin/env bash
# The GPU runs a maintainer repeats on the lent CUDA machine, in phases that each fit one call (benchmarks/README.md
# says how to stage Warp there). From the checkout root, after `. .device/install.sh`:
#
#   bash benchmarks/gpu_session.sh PHASE        # files go to $OUT (default out/)
#
#   tests      the CUDA-parametrised tests (WARPSPH_TEST_DEVICES=cuda:0 pytest -k cuda tests; $TESTS_S s, default 400)
#   bench      the speed tables: delta, riemann_sigma+test1 and delta:quadratic,consistent on the beam (H/dx 10, 20,
#              40) and the 10 k block with lanes 1 and 32; every variant at 1 M, delta and riemann_sigma+test1 at 4 M;
#              a rebuild-every-evaluation row (skin 0) and a random-order row; with bench_old/ (a copy of an older
#              checkout, git-excluded) its rows beside them
#   target     under 7 minutes: the speed-target rows (riemann_sigma+test1 at 1 M particles in <= 1 ns per
#              particle-step; the H/dx = 20 beam at >= 20 000 steps/s): the 1 M block with fresh, step_start and
#              previous_step gradients and both integrators, the one pair loop a step capped at 96 registers, the
#              H/dx = 20 beam (8 lanes) with both integrators; then the integrators' CUDA tests
#   targetmin  under 4 minutes: target's core rows alone (midpoint with fresh gradients, extrapolated with
#              previous_step; the cap-96 row) and the one-pass CUDA tests, for a lease with little time left
#   accuracy   the beam accuracy rows with the ghost clamp at H/dx $RES (default 40) for $VARIANTS (default the three
#              [quadratic, consistent] variants), CUDA math $MATH (exact, default, or fast); resumable table
#   ncu        Nsight Compute sections of the two pair loops (riemann_sigma+test1: the 1 M block at one thread per
#              particle, the H/dx = 20 beam at 8 lanes) and the registers and spills of the compiled pair loops
set -u
PHASES="tests bench target targetmin accuracy ncu"
if [[ " $PHASES " != *" ${1:-tests} "* ]]; then  # before nvidia-smi: a typo must not cost a GPU call
  echo "gpu_session.sh: unknown phase '${1:-}'; one of: $PHASES" >&2
  exit 2
fi
export OUT=${OUT:-out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
B="python3 -m benchmarks.bench --device cuda:0 --target-s 0.3"
PYTEST_LINES='^E |passed|failed|rror|^FAILED'
one_pass_r96() {  # TIMEOUT BUDGET PHASE: the 1 M one pass of riemann_sigma+test1 capped at 96 registers: 20 warps
  # per multiprocessor instead of 16, for 16 B of spills
  timeout "$1" $B --beam --sizes 1000000 --schemes riemann_sigma+test1 --midpoint-gradients previous_step \
    --integrators extrapolated --max-registers 96 --budget-s "$2" --json "$OUT/bench_$3_r96.json" 2>&1 \
    | tee "$OUT/bench_$3_r96.txt"
}
case "${1:-tests}" in
tests)
  WARPSPH_TEST_DEVICES=cuda:0 timeout ${TESTS_S:-400} python3 -m pytest -q --tb=short -k cuda tests 2>&1 \
    | grep -E "$PYTEST_LINES" | head -60 | tee "$OUT/pytest_cuda.txt" ;;
bench)
  $B --beam 10 20 40 --schemes delta riemann_sigma+test1 delta:quadratic,consistent --lanes 1 32 --sizes 10000 \
    --budget-s 170 --json "$OUT/bench_small.json" 2>&1 | tee "$OUT/bench_small.txt"
  $B --beam --sizes 1000000 --full-sizes 4000000 --budget-s 150 --json "$OUT/bench_large.json" 2>&1 | tee "$OUT/bench_large.txt"
  $B --beam 20 --sizes 1000000 --schemes delta --skin 0 --budget-s 40 --json "$OUT/bench_skin0.json" 2>&1 | tee "$OUT/bench_skin0.txt"
  $B --beam --sizes 1000000 --schemes delta --orders shuffled --budget-s 40 --json "$OUT/bench_shuffled.json" 2>&1 | tee "$OUT/bench_shuffled.txt"
  if [ -d bench_old ]; then  # an older checkout (git archive <rev>, git-excluded), timed on the same machine
    (cd bench_old && PYTHONPATH=/tmp/site:$PWD $B --beam 20 --sizes 10000 1000000 --schemes delta riemann_sigma+test1 \
      --budget-s 60 --json "$OUT/bench_old.json" 2>&1 | tee "$OUT/bench_old.txt")
  fi ;;
target)
  timeout 150 $B --beam --sizes 1000000 --schemes riemann_sigma+test1 --midpoint-gradients fresh step_start previous_step \
    --integrators midpoint extrapolated --budget-s 120 --json "$OUT/bench_target.json" 2>&1 | tee "$OUT/bench_target.txt"
  one_pass_r96 40 25 target
  timeout 60 $B --beam 20 --sizes --schemes riemann_sigma+test1 --lanes 8 --integrators midpoint extrapolated \
    --midpoint-gradients fresh previous_step --budget-s 45 --json "$OUT/bench_target_beam.json" 2>&1 \
    | tee "$OUT/bench_target_beam.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 150 python3 -m pytest -q --tb=short \
    -k "cuda and (extrapolated or second_order or previous_step or renormalising)" tests/unit/test_integrate.py \
    tests/unit/test_neighbours.py tests/integration/test_midpoint_gradients.py 2>&1 | grep -E "$PYTEST_LINES" | head -30 \
    | tee "$OUT/pytest_cuda_integrators.txt" ;;
targetmin)
  timeout 80 $B --beam --sizes 1000000 --schemes riemann_sigma+test1 --midpoint-gradients fresh previous_step \
    --integrators midpoint extrapolated --budget-s 60 --json "$OUT/bench_targetmin.json" 2>&1 | tee "$OUT/bench_targetmin.txt"
  one_pass_r96 35 20 targetmin
  timeout 45 $B --beam 20 --sizes --schemes riemann_sigma+test1 --lanes 8 --integrators midpoint extrapolated \
    --midpoint-gradients fresh previous_step --budget-s 30 --json "$OUT/bench_targetmin_beam.json" 2>&1 \
    | tee "$OUT/bench_targetmin_beam.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 70 python3 -m pytest -q --tb=short -k "cuda and renormalising" \
    tests/integration/test_midpoint_gradients.py 2>&1 | grep -E "$PYTEST_LINES" | head -30 \
    | tee "$OUT/pytest_cuda_targetmin.txt" ;;
accuracy)
  python3 -m validation.beam.accuracy --device cuda:0 --clamp ghosts --resolutions ${RES:-40} --math ${MATH:-exact} \
    --variants ${VARIANTS:-riemann_p+pu:quadratic,consistent riemann_sigma+test1:quadratic,consistent delta:quadratic,consistent} \
    --table "$OUT/beam_accuracy_ghosts.jsonl" --runs /tmp/accuracy_runs 2>&1 | tee -a "$OUT/beam_accuracy_ghosts.txt" ;;
ncu)
  S="--section SpeedOfLight --section Occupancy --section LaunchStats --section ComputeWorkloadAnalysis --section MemoryWorkloadAnalysis --section WarpStateStats"
  timeout 200 ncu --clock-control none -k regex:"rates|renormalise" --launch-skip 4 --launch-count 2 $S \
    python3 -m benchmarks.bench --device cuda:0 --beam --sizes 1000000 --schemes riemann_sigma+test1 --steps 4 --no-graph \
    > "$OUT/ncu_block.txt" 2>&1
  timeout 150 ncu --clock-control none -k regex:"rates|renormalise" --launch-skip 4 --launch-count 2 $S \
    python3 -m benchmarks.bench --device cuda:0 --beam 20 --sizes --schemes riemann_sigma+test1 --lanes 8 --steps 4 --no-graph \
    > "$OUT/ncu_beam.txt" 2>&1
  for f in $(find ~/.cache/warp -name "*rates*.cubin" -o -name "*renormalise*.cubin" -o -name "*gradient*.cubin"); do
    echo "$f"; cuobjdump --dump-resource-usage "$f" | grep -E "REG|STACK"; done > "$OUT/registers.txt" 2>&1
  for f in $(find ~/.cache/warp -name "*.ptx" | grep -E "rates|gradient"); do echo "$f"; ptxas -arch=sm_90 -v "$f" -o /dev/null 2>&1 \
    | grep -E "registers|spill"; done >> "$OUT/registers.txt" 2>&1 ;;
esac
