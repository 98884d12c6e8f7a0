"""Command line: ``warpsph run CASE [--device cpu|cuda:0] [--set k=v ...] [--out FILE]``,
``warpsph report FILE [--json]``."""

from __future__ import annotations

import argparse
import sys


def _parser():
    p = argparse.ArgumentParser(prog="warpsph", description="SPH for elastic structures on NVIDIA Warp")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a case file")
    r.add_argument("case", help="case file (TOML), e.g. cases/beam.toml")
    r.add_argument("--device", default="cpu", help="cpu (default), cuda or cuda:N")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a case key; the value is a TOML literal, a bare word is a string")
    r.add_argument("--out", help="output HDF5 file (default out/<case name>.h5)")
    r.add_argument("--no-graph", action="store_true", help="launch kernels one by one on CUDA (no CUDA graph)")
    q = sub.add_parser("report", help="accuracy report of a beam run file")
    q.add_argument("file")
    q.add_argument("--json", action="store_true", help="print the metrics as JSON")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .case import CaseError

    try:
        if args.command == "run":
            from .case import load_case, parse_overrides
            from .runner import run

            case = load_case(args.case, parse_overrides(args.overrides))
            result = run(case, device=args.device, out=args.out, use_graph=False if args.no_graph else None)
            return 0 if result.status == "ok" else 3
        if args.command == "report":
            from pathlib import Path

            from .report import format_report, report, to_json

            if not Path(args.file).is_file():
                raise CaseError(f"file not found: {args.file}")
            m = report(args.file)
            print(to_json(m) if args.json else format_report(m))
            return 0
    except CaseError as exc:
        for line in exc.problems:
            print(f"warpsph: error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("warpsph: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"warpsph: error: {exc}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
