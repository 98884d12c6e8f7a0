#!/usr/bin/env bash
# GPU session on the lent machine (see README, "GPU"), in phases that each fit one call:
#   benchmarks/gpu_session.sh scarce    under 4 minutes: the CUDA lanes tests (kernels compiled in parallel first), the
#                                  beam (lanes 1, 8, 32) and the 1 M block, register caps none and 128
#   benchmarks/gpu_session.sh first     under 7 minutes: the CUDA lanes tests, the beam with every lane count (1 to 32),
#                                  the 1 M block with register caps none and 128
#   benchmarks/gpu_session.sh open      under 6 minutes: what the H100 rows of 2026-12-15 left open: lanes 1 to 32 at
#                                  H/dx 40 (the one-thread crossover), the 4 M block fresh and step_start, the wedge
#                                  (H/dx 6) fresh and step_start as whole runs
#   benchmarks/gpu_session.sh item19    under 9.5 minutes: PERFORMANCE items 18 to 23 on a GPU: now and bench_head/ (git archive
#                                  of 020a5ae, before item 18) at H/dx 20 (8 lanes) and 1 M (one lane), fresh and
#                                  step_start; now at 1 M with step_start, exact and fast math, and register caps 72 and 64
#                                  for riemann_sigma+test1; each pass alone at 1 M (benchmarks/pass_times.py --both: the
#                                  one-material loops beside the general ones); then the CUDA pair-loop tests
#   benchmarks/gpu_session.sh lanes     threads per particle 1 to 32 on the beam at H/dx 20 and 40, 4 to 16 with
#                                  register caps 168 and 128; at 1 M exact and fast math, caps none, 168, 128;
#                                  with bench_head/ (an earlier checkout, git-excluded) its rows first
#   benchmarks/gpu_session.sh ncu       Nsight Compute sections of the two pair loops (riemann_sigma+test1, 1 M block,
#                                  one thread per particle; the beam with 8 lanes), and their registers
#   benchmarks/gpu_session.sh order     lattice against Z-order (solver.particle_order = "morton") at H/dx 20 and 1 M
#   benchmarks/gpu_session.sh tests     CUDA-parametrised tests
#   benchmarks/gpu_session.sh bench     issue-7 benchmark: the skin list with lanes 1 and 32, every variant at 1 M
#                                  and 4 M, rebuild-every-evaluation and random-order rows; with bench_old/
#                                  (a copy of an older checkout) the same rows for it
#   benchmarks/gpu_session.sh item23min    under 3.5 minutes: the 1 M block only, now and bench_head/, fresh and step_start,
#                                  and the one-material pass times of riemann_sigma+test1
#   benchmarks/gpu_session.sh item19short  about 5 minutes: item19 without the fast-math and register-cap rows
#   benchmarks/gpu_session.sh target    under 7 minutes: the issue-7 target rows alone, riemann_sigma+test1 on the 1 M block,
#                                  fresh, step_start and the extrapolated integrator (fresh and previous_step, the last
#                                  also with a register cap of 96), then on the
#                                  H/dx = 20 beam (8 lanes), midpoint and extrapolated (fresh and previous_step); then the
#                                  integrators' CUDA tests (for a lease with little time)
#   benchmarks/gpu_session.sh targetmin under 4 minutes: target's core rows alone (1 M block and H/dx = 20 beam, midpoint with
#                                  fresh gradients and extrapolated with previous_step; at 1 M the last also with a
#                                  register cap of 96) and the one-pass CUDA tests
#   benchmarks/gpu_session.sh fastacc   under 9 minutes: beam accuracy rows (ghost clamp, H/dx $RES, default 20) with exact
#                                  and fast math (solver.fast_math), delta, riemann_sigma+test1 and riemann_p+pu
#   benchmarks/gpu_session.sh accuracy  beam accuracy rows with the ghost clamp, [quadratic, consistent], H/dx $RES
#                                  (default 40; resumable table)
set -u
PHASES="scarce first open item19 lanes ncu order tests bench item23min item19short target targetmin fastacc accuracy"
if [[ " $PHASES " != *" ${1:-tests} "* ]]; then  # before nvidia-smi: a typo must not cost a GPU call
  echo "gpu_session.sh: unknown phase '${1:-}'; one of: $PHASES" >&2
  exit 2
fi
export OUT=${OUT:-out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
B="python3 -m benchmarks.bench --device cuda:0 --target-s 0.3"
one_pass_r96() {  # TIMEOUT BUDGET PHASE: the 1 M one pass of riemann_sigma+test1 capped at 96 registers, 20 warps per
  # multiprocessor instead of 16 for 16 B of spill (PERFORMANCE item 26)
  timeout "$1" $B --beam --sizes 1000000 --schemes riemann_sigma+test1 --midpoint-gradients previous_step \
    --integrators extrapolated --max-registers 96 --budget-s "$2" --json "$OUT/bench_$3_r96.json" 2>&1 \
    | tee "$OUT/bench_$3_r96.txt"
}
case "${1:-tests}" in
scarce)
  timeout 70 python3 -m benchmarks.precompile_tests cuda:0 2>&1 | tail -2 | tee "$OUT/precompile.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 60 python3 -m pytest -q --tb=short -k "cuda and (cooperative or register_cap)" \
    tests/test_neighbours.py 2>&1 | grep -E "^E |passed|failed|rror|^FAILED" | head -30 | tee "$OUT/pytest_cuda_lanes.txt"
  timeout 110 $B --beam 20 --sizes 1000000 --schemes riemann_sigma+test1 delta --lanes 1 8 32 --block-lanes 1 \
    --max-registers 0 128 --budget-s 95 --json "$OUT/bench_scarce.json" 2>&1 | tee "$OUT/bench_scarce.txt" ;;
first)
  timeout 70 python3 -m benchmarks.precompile_tests cuda:0 2>&1 | tail -2 | tee "$OUT/precompile.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 60 python3 -m pytest -q --tb=short -k "cuda and (cooperative or register_cap or step_start)" \
    tests/test_neighbours.py 2>&1 | grep -E "^E |passed|failed|rror|^FAILED" | head -30 | tee "$OUT/pytest_cuda_lanes.txt"
  timeout 170 $B --beam 20 --sizes --schemes riemann_sigma+test1 delta --lanes 1 2 4 8 16 32 --budget-s 150 --profile \
    --json "$OUT/bench_first.json" 2>&1 | tee "$OUT/bench_first.txt"
  timeout 100 $B --beam --sizes 1000000 --schemes riemann_sigma+test1 delta --lanes 1 --max-registers 0 128 \
    --budget-s 80 --json "$OUT/bench_first_1m.json" 2>&1 | tee "$OUT/bench_first_1m.txt"
  if [ -d bench_head ]; then  # an earlier checkout (git archive <rev>, git-excluded), same machine
    (cd bench_head && PYTHONPATH=/tmp/site:$PWD timeout 100 $B --beam 20 --sizes 1000000 --schemes delta \
      riemann_sigma+test1 --lanes 1 32 --budget-s 80 --json "$OUT/bench_head.json" 2>&1 | tee "$OUT/bench_head.txt")
  fi ;;
open)
  timeout 120 $B --beam 40 --sizes --schemes delta riemann_sigma+test1 --lanes 1 4 8 16 32 --budget-s 100 \
    --json "$OUT/bench_open_lanes40.json" 2>&1 | tee "$OUT/bench_open_lanes40.txt"
  timeout 100 $B --beam --sizes 4000000 --schemes delta riemann_sigma+test1 --midpoint-gradients fresh step_start \
    --budget-s 80 --json "$OUT/bench_open_4m.json" 2>&1 | tee "$OUT/bench_open_4m.txt"
  for g in fresh step_start; do
    timeout 60 python3 -m warpsph.cli run cases/wedge.toml --device cuda:0 --set geometry.resolution=6 \
      --set solver.midpoint_gradients=$g --out "/tmp/wedge_$g.h5" 2>&1 | tail -2 | tee "$OUT/wedge_$g.txt"
    python3 -m warpsph.analysis.wedge "/tmp/wedge_$g.h5" 2>&1 | tail -1 | tee -a "$OUT/wedge_$g.txt"
  done ;;
item19)
  A="--beam 20 --sizes 1000000 --schemes delta riemann_sigma+test1 --lanes 8 --block-lanes 1 --midpoint-gradients fresh step_start"
  timeout 85 $B $A --budget-s 70 --json "$OUT/bench_item19.json" 2>&1 | tee "$OUT/bench_item19.txt"
  [ -d bench_head ] && (cd bench_head && PYTHONPATH=/tmp/site:$PWD timeout 85 $B $A --budget-s 70 \
    --json "$OUT/bench_item19_bench_head.json" 2>&1 | tee "$OUT/bench_item19_bench_head.txt")  # 020a5ae, before item 18
  M="--beam --sizes 1000000 --midpoint-gradients step_start --math exact fast"
  timeout 70 $B $M --schemes delta riemann_sigma+test1 --budget-s 55 --json "$OUT/bench_item19_again.json" 2>&1 \
    | tee "$OUT/bench_item19_again.txt"
  timeout 70 $B $M --schemes riemann_sigma+test1 --max-registers 72 64 --budget-s 55 \
    --json "$OUT/bench_item19_caps.json" 2>&1 | tee "$OUT/bench_item19_caps.txt"  # 28 and 32 warps/SM, with spills
  # each pass alone at 1 M, the one-material loops beside the general ones (item 23)
  timeout 80 python3 -m benchmarks.pass_times --device cuda:0 --size 1000000 --reps 50 --both \
    --variants delta riemann_sigma+test1 riemann_p+pu --json "$OUT/pass_times.json" 2>&1 | tee "$OUT/pass_times.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 150 python3 -m pytest -q --tb=short \
    -k "cuda and (cooperative or step_start or lanes or register_cap or graph or fused or muscl or ghost or views or material)" \
    tests/test_neighbours.py tests/test_midpoint_gradients.py tests/test_riemann.py tests/test_ghosts.py tests/test_records.py \
    2>&1 | grep -E "^E |passed|failed|rror|^FAILED" | head -30 | tee "$OUT/pytest_cuda.txt"
  R="tests/test_records.py::test_the_reader_returns_what_was_written"  # two of its layouts (each compiles a kernel)
  WARPSPH_TEST_DEVICES=cuda:0 timeout 30 python3 -m pytest -q --tb=short "$R[cuda:0-riemann_sigma+test1]" \
    "$R[cuda:0-riemann_p+pu:quadratic,consistent]" 2>&1 | grep -E "^E |passed|failed|rror|^FAILED" | tee -a "$OUT/pytest_cuda.txt" ;;
lanes)
  if [ -d bench_head ]; then  # the step before this phase's changes (git archive <rev>, git-excluded), same machine
    (cd bench_head && PYTHONPATH=/tmp/site:$PWD $B --beam 20 --sizes 1000000 --schemes delta riemann_sigma+test1 \
      --lanes 1 32 --budget-s 50 --json "$OUT/bench_head.json" 2>&1 | tee "$OUT/bench_head.txt")
  fi
  $B --beam 20 40 --sizes --schemes delta riemann_sigma+test1 --lanes 1 2 4 8 16 32 --budget-s 100 \
    --json "$OUT/bench_lanes.json" 2>&1 | tee "$OUT/bench_lanes.txt"
  $B --beam 20 --sizes --schemes delta riemann_sigma+test1 --lanes 4 8 16 --max-registers 168 128 --budget-s 60 \
    --json "$OUT/bench_lanes_regs.json" 2>&1 | tee "$OUT/bench_lanes_regs.txt"
  $B --beam --sizes 1000000 --schemes delta riemann_sigma+test1 --lanes 1 --math exact fast --max-registers 0 168 128 \
    --budget-s 100 --json "$OUT/bench_regs.json" 2>&1 | tee "$OUT/bench_regs.txt" ;;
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
order)
  $B --beam 20 --sizes 1000000 --schemes delta riemann_sigma+test1 --orders lattice morton --budget-s 60 \
    --json "$OUT/bench_order.json" 2>&1 | tee "$OUT/bench_order.txt" ;;
tests)
  WARPSPH_TEST_DEVICES=cuda:0 timeout ${TESTS_S:-400} python3 -m pytest -q --tb=short -k cuda tests 2>&1 \
    | grep -E "^E |passed|failed|rror|^FAILED" | head -60 | tee "$OUT/pytest_cuda.txt" ;;
bench)
  $B --beam 10 20 40 --schemes delta riemann_sigma+test1 delta:quadratic,consistent --lanes 1 32 --sizes 10000 \
    --budget-s 170 --json "$OUT/bench_small.json" 2>&1 | tee "$OUT/bench_small.txt"
  $B --beam --sizes 1000000 --full-sizes 4000000 --budget-s 150 --json "$OUT/bench_large.json" 2>&1 | tee "$OUT/bench_large.txt"
  $B --beam 20 --sizes 1000000 --schemes delta --skin 0 --budget-s 40 --json "$OUT/bench_skin0.json" 2>&1 | tee "$OUT/bench_skin0.txt"
  $B --beam --sizes 1000000 --schemes delta --orders shuffled --budget-s 40 --json "$OUT/bench_shuffled.json" 2>&1 | tee "$OUT/bench_shuffled.txt"
  if [ -d bench_old ]; then
    (cd bench_old && PYTHONPATH=/tmp/site:$PWD $B --beam 20 --sizes 10000 1000000 --schemes delta riemann_sigma+test1 \
      --budget-s 60 --json "$OUT/bench_old.json" 2>&1 | tee "$OUT/bench_old.txt")
  fi ;;
item23min)
  A="--beam --sizes 1000000 --schemes riemann_sigma+test1 delta --midpoint-gradients fresh step_start"
  timeout 75 $B $A --budget-s 50 --json "$OUT/bench_item23min.json" 2>&1 | tee "$OUT/bench_item23min.txt"
  [ -d bench_head ] && (cd bench_head && PYTHONPATH=/tmp/site:$PWD timeout 75 $B $A --budget-s 50 \
    --json "$OUT/bench_item23min_bench_head.json" 2>&1 | tee "$OUT/bench_item23min_bench_head.txt")
  timeout 50 python3 -m benchmarks.pass_times --device cuda:0 --size 1000000 --reps 20 --both --variants riemann_sigma+test1 \
    --json "$OUT/pass_times.json" 2>&1 | tee "$OUT/pass_times.txt" ;;
item19short)
  A="--beam 20 --sizes 1000000 --schemes delta riemann_sigma+test1 --lanes 8 --block-lanes 1 --midpoint-gradients fresh step_start"
  timeout 80 $B $A --budget-s 60 --json "$OUT/bench_item19.json" 2>&1 | tee "$OUT/bench_item19.txt"
  [ -d bench_head ] && (cd bench_head && PYTHONPATH=/tmp/site:$PWD timeout 80 $B $A --budget-s 60 \
    --json "$OUT/bench_item19_bench_head.json" 2>&1 | tee "$OUT/bench_item19_bench_head.txt")
  timeout 60 python3 -m benchmarks.pass_times --device cuda:0 --size 1000000 --reps 30 --both \
    --variants riemann_sigma+test1 delta --json "$OUT/pass_times.json" 2>&1 | tee "$OUT/pass_times.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 80 python3 -m pytest -q --tb=short \
    -k "cuda and (cooperative or step_start or graph or fused or muscl or fluid or views or material)" \
    tests/test_neighbours.py tests/test_midpoint_gradients.py tests/test_riemann.py tests/test_records.py 2>&1 \
    | grep -E "^E |passed|failed|rror|^FAILED" | head -30 | tee "$OUT/pytest_cuda.txt" ;;
targetmin)
  timeout 80 $B --beam --sizes 1000000 --schemes riemann_sigma+test1 --midpoint-gradients fresh previous_step \
    --integrators midpoint extrapolated --budget-s 60 --json "$OUT/bench_targetmin.json" 2>&1 | tee "$OUT/bench_targetmin.txt"
  one_pass_r96 35 20 targetmin
  timeout 45 $B --beam 20 --sizes --schemes riemann_sigma+test1 --lanes 8 --integrators midpoint extrapolated \
    --midpoint-gradients fresh previous_step --budget-s 30 --json "$OUT/bench_targetmin_beam.json" 2>&1 \
    | tee "$OUT/bench_targetmin_beam.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 70 python3 -m pytest -q --tb=short -k "cuda and renormalising" \
    tests/test_midpoint_gradients.py 2>&1 | grep -E "^E |passed|failed|rror|^FAILED" | head -30 \
    | tee "$OUT/pytest_cuda_targetmin.txt" ;;
target)
  timeout 150 $B --beam --sizes 1000000 --schemes riemann_sigma+test1 --midpoint-gradients fresh step_start previous_step \
    --integrators midpoint extrapolated --budget-s 120 --json "$OUT/bench_target.json" 2>&1 | tee "$OUT/bench_target.txt"
  one_pass_r96 40 25 target
  timeout 60 $B --beam 20 --sizes --schemes riemann_sigma+test1 --lanes 8 --integrators midpoint extrapolated \
    --midpoint-gradients fresh previous_step --budget-s 45 --json "$OUT/bench_target_beam.json" 2>&1 \
    | tee "$OUT/bench_target_beam.txt"
  WARPSPH_TEST_DEVICES=cuda:0 timeout 150 python3 -m pytest -q --tb=short \
    -k "cuda and (extrapolated or second_order or previous_step or renormalising)" tests/test_integrate.py \
    tests/test_neighbours.py tests/test_midpoint_gradients.py 2>&1 | grep -E "^E |passed|failed|rror|^FAILED" | head -30 \
    | tee "$OUT/pytest_cuda_integrators.txt" ;;
fastacc)
  for m in exact fast; do  # the accuracy rows with CUDA's approximate division and square root beside exact
    timeout 280 python3 -m validation.beam.accuracy --device cuda:0 --clamp ghosts --resolutions ${RES:-20} --math $m \
      --variants ${VARIANTS:-delta riemann_sigma+test1 riemann_p+pu} --table "$OUT/beam_accuracy_math.jsonl" \
      --runs /tmp/accuracy_runs 2>&1 | tee -a "$OUT/beam_accuracy_math.txt"
  done ;;
accuracy)
  python3 -m validation.beam.accuracy --device cuda:0 --clamp ghosts --resolutions ${RES:-40} \
    --variants ${VARIANTS:-riemann_p+pu:quadratic,consistent riemann_sigma+test1:quadratic,consistent delta:quadratic,consistent} \
    --table "$OUT/beam_accuracy_ghosts.jsonl" --runs /tmp/accuracy_runs 2>&1 | tee "$OUT/beam_accuracy_ghosts.txt" ;;
esac
