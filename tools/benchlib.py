"""Timing helpers shared by the benchmark tools (tools/bench.py, tools/bench_beam.py).

``measure(run, device)`` times ``run(n)`` (n repetitions of the measured work, e.g.
``Solver.advance`` over n steps) between two device synchronisations. Without a fixed
count it first times a probe of ``PROBE`` repetitions, then a second probe scaled to a
tenth of ``target_s``, and scales that so the timed section lasts about ``target_s`` seconds.
"""

from __future__ import annotations

import platform
import time

import warp as wp

from warpsph.schemes import get_scheme, parse_variant

PROBE = 2  #: repetitions of the probe run (Solver.advance needs an even count)
MAX_REPS = 200_000


def device_name(dev) -> str:
    """The GPU's name (e.g. "NVIDIA H100 80GB HBM3") or the host's processor."""
    return dev.name if dev.is_cuda else platform.processor() or platform.machine()


def variant_scheme(label: str):
    """The Scheme of a variant label (see ``parse_variant``)."""
    return get_scheme(*parse_variant(label))


def timed(run, n: int, device) -> float:
    """Wall time [s] of ``run(n)``, synchronised before and after."""
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    run(n)
    wp.synchronize_device(device)
    return time.perf_counter() - t0


def reps_for(probe_s: float, probe_reps: int, target_s: float) -> int:
    """Even repetition count that makes the timed section last about ``target_s`` [s]."""
    per_rep = max(probe_s / probe_reps, 1e-9)
    n = int(round(target_s / per_rep / 2.0)) * 2
    return min(max(n, PROBE), MAX_REPS)


def measure(run, device, reps: int | None = None, target_s: float = 1.0):
    """(repetitions, wall time [s]) of ``run``; ``reps`` None picks them from a probe.

    The caller has already run ``run`` once (compilation, graph capture).
    """
    if reps is None:
        first = reps_for(timed(run, PROBE, device), PROBE, 0.1 * target_s)
        reps = reps_for(timed(run, first, device), first, target_s)
    return reps, timed(run, reps, device)
