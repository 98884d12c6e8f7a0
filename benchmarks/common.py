"""Timing helpers shared by the benchmark tools (`benchmarks.bench`, `benchmarks.bench_beam`), and the argument
types the tools' parsers, the validation scripts' too, check their input with (variant labels, devices, bounds,
output files).

``measure(run, device)`` times ``run(n)`` (n repetitions of the measured work, e.g.
``Solver.advance`` over n steps) between two device synchronisations. Without a fixed
count it first times a probe of ``PROBE`` repetitions, then a second probe scaled to a
tenth of ``target_s``, and scales that so the timed section lasts about ``target_s`` seconds.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import warp as wp

from warpsph.schema import CaseError
from warpsph.runtime.runner import device_problems
from warpsph.schemes import get_scheme
from warpsph.schemes.base import parse_variant
from warpsph.analysis.sweep import device_name as sweep_device_name

PROBE = 2  #: repetitions of the probe run (Solver.advance needs an even count)
MAX_REPS = 200_000


def device_name(dev) -> str:
    """The GPU's name (e.g. "NVIDIA H100 80GB HBM3") or the host's processor, as the sweep tables name it."""
    return dev.name if dev.is_cuda else sweep_device_name("cpu")


# -- argument types for the tools' parsers: a bad value is one argparse error line (exit 2), before any run --

def variant_arg(text: str) -> str:
    """A variant label scheme[+muscl][:gradient,momentum] that names a scheme (else an argparse error)."""
    try:
        variant_scheme(text)
    except (CaseError, ValueError) as exc:  # parse_variant raises ValueError, get_scheme CaseError
        msg = "; ".join(exc.problems) if isinstance(exc, CaseError) else str(exc)
        raise argparse.ArgumentTypeError(f"{text!r}: not a variant (scheme[+muscl][:gradient,momentum]): {msg}")
    return text


def variant_or_all_arg(text: str) -> str:
    """``all`` or a variant label (`variant_arg`)."""
    return text if text == "all" else variant_arg(text)


def device_arg(text: str) -> str:
    """cpu, cuda or cuda:N that this machine has."""
    if problems := device_problems(text):
        raise argparse.ArgumentTypeError("; ".join(problems))
    return text


def at_least(kind, low, what: str = ""):
    """An argparse type: a ``kind`` (int or float) >= ``low``."""
    return _bounded(kind, lambda v: v >= low, f">= {low}" + (f" ({what})" if what else ""))


def positive(kind=float):
    """An argparse type: a ``kind`` > 0."""
    return _bounded(kind, lambda v: v > 0, "> 0")


def _bounded(kind, ok, rule: str):
    def check(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: not {'an integer' if kind is int else 'a number'}") from None
        if not ok(v):  # NaN fails every comparison
            raise argparse.ArgumentTypeError(f"{text!r}: must be {rule}")
        return v
    return check


def output_arg(text: str) -> str:
    """A file to write: its folder is created (the tools' default outputs live in out/, which a clone lacks)."""
    Path(text).expanduser().resolve().parent.mkdir(parents=True, exist_ok=True)
    return text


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
