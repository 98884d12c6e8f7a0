"""Command line::

    warpsph run CASE [--device cpu|cuda|cuda:N] [--set k=v ...] [--out FILE] [--no-graph]
    warpsph run --resume FILE [--device ...] [--set time.end=...]
    warpsph report FILE [--json]
    warpsph export FILE --vtk DIR

Exit codes: 0 done; 2 bad input (case, device or file: one ``warpsph: error:`` line per
problem, all at once); 3 the run failed (guard diagnostic on stderr, ``status`` in the
file); 128 + signal number (130 SIGINT, 143 SIGTERM) interrupted after writing a checkpoint.
"""

from __future__ import annotations

import argparse
import sys

EXIT_BAD_INPUT = 2
EXIT_FAILED = 3


def _parser():
    p = argparse.ArgumentParser(prog="warpsph", description="SPH for elastic structures on NVIDIA Warp")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a case file, or continue a run with --resume")
    r.add_argument("case", nargs="?", help="case file (TOML), e.g. cases/beam.toml")
    r.add_argument("--resume", metavar="FILE", help="continue the run in FILE from its last checkpoint")
    r.add_argument("--device", help="cpu (default; with --resume: the run's device), cuda or cuda:N")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a case key; the value is a TOML literal, a bare word is a string")
    r.add_argument("--out", help="output HDF5 file (default out/<case name>.h5)")
    r.add_argument("--no-graph", action="store_true", help="launch kernels one by one on CUDA (no CUDA graph)")
    q = sub.add_parser("report", help="accuracy report of a beam run file")
    q.add_argument("file")
    q.add_argument("--json", action="store_true", help="print the metrics as JSON")
    e = sub.add_parser("export", help="export the snapshots of a run file for ParaView")
    e.add_argument("file")
    e.add_argument("--vtk", required=True, metavar="DIR", help="directory for the .vtp files and the .pvd index")
    return p


def _run(args) -> int:
    from .case import CaseError, load_case, parse_overrides
    from .runner import device_problems, resume, run

    if bool(args.case) == bool(args.resume):
        raise CaseError("run: give either a case file or --resume FILE")
    if args.resume and args.out:
        raise CaseError("--out: a resumed run appends to its own file; drop --out")
    problems, case, overrides = [], None, {}
    try:
        overrides = parse_overrides(args.overrides)
        if args.case:
            case = load_case(args.case, overrides)
    except CaseError as exc:
        problems += exc.problems
    if args.device is not None or args.case:
        problems += device_problems(args.device or "cpu")
    if problems:
        raise CaseError(problems)
    graph = False if args.no_graph else None
    if args.resume:
        result = resume(args.resume, device=args.device, overrides=overrides, use_graph=graph)
    else:
        result = run(case, device=args.device or "cpu", out=args.out, use_graph=graph)
    if result.signal:
        return 128 + result.signal
    return 0 if result.status == "ok" else EXIT_FAILED


def _report(args) -> int:
    from pathlib import Path

    from .case import CaseError
    from .report import format_report, report, to_json

    if not Path(args.file).is_file():
        raise CaseError(f"file not found: {args.file}")
    m = report(args.file)
    print(to_json(m) if args.json else format_report(m))
    return 0


def _export(args) -> int:
    from .export import export_vtk

    pvd = export_vtk(args.file, args.vtk)
    print(f"wrote {pvd}", file=sys.stderr)
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .case import CaseError

    try:
        return {"run": _run, "report": _report, "export": _export}[args.command](args)
    except CaseError as exc:
        for line in exc.problems:
            print(f"warpsph: error: {line}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("warpsph: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"warpsph: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
