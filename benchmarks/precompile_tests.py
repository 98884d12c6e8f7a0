#!/usr/bin/env python3
"""Compile, in parallel threads, the CUDA pair loops that tests/unit/test_neighbours.py's cooperative
and build-option tests launch, so that a short GPU lease spends its time on the tests rather than
on compiling their kernels one after another (Warp's kernel cache keeps them for pytest).

    python -m benchmarks.precompile_tests cuda:0
"""

from __future__ import annotations

import sys
import time

import warp as wp

from warpsph.engine.loops import LoopBuild
from warpsph.schemes import get_scheme
from warpsph.solver import compile_pair_loops

#: (scheme, lanes) of test_cooperative_pair_loops_give_the_serial_rates, plus the build-option test
PLAN = [(("delta", "none", "quadratic", "consistent"), 32), (("riemann_sigma", "test1"), 4), (("riemann_p", "pu"), 16)]


def main(device: str = "cuda:0"):
    wp.config.quiet = True
    wp.config.enable_cpu_blocks = True  # as the tests set it (a CPU smoke run)
    wp.init()
    t0 = time.perf_counter()
    # the tests' blocks are of one material: their Solvers build the one-material loops (`LoopBuild`)
    builds = [(get_scheme(*s), LoopBuild(n, one_material=True)) for s, n in PLAN]
    builds += [(get_scheme(*s), LoopBuild(1, one_material=True)) for s, _ in PLAN]
    builds += [(get_scheme("riemann_sigma", "test1"), LoopBuild(1, max_registers=96, one_material=True)),
               (get_scheme("riemann_sigma", "test1"), LoopBuild(1, fast_math=True, one_material=True))]
    # test_one_material_loops_give_the_general_rates: both forms at 8 lanes (the default for its 96 particles);
    # the general riemann_sigma+test1 serves the two-material test too
    one_vs_general = (("riemann_sigma", "test1"), ("riemann_p", "pu", "linear", "consistent"),
                      ("delta", "none", "quadratic", "consistent"))
    builds += [(get_scheme(*s), LoopBuild(8, one_material=one)) for s in one_vs_general for one in (True, False)]
    compile_pair_loops(builds, device, max_workers=16, stored=True)
    n = len(builds)
    print(f"the pair loops of {n} builds compiled in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    if len(sys.argv) > 2 or sys.argv[1:2] in (["-h"], ["--help"]):
        sys.exit(__doc__)
    main(*sys.argv[1:])
