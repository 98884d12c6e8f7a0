"""Command line: ``warpsph run CASE [--device cpu|cuda:0] [--set k=v ...] [--out FILE]``,
``warpsph report FILE [--json]``, ``warpsph sweep SPEC``, ``warpsph chart TABLE... --out DIR``,
``warpsph render FILE... --field NAME --time T --out PNG``, ``warpsph stability FILE``."""

from __future__ import annotations

import argparse
import sys


def _parser():
    from .render import FIELDS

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
    w = sub.add_parser("sweep", help="run a grid of cases (resumable) into one results table")
    w.add_argument("spec", help="sweep file (TOML), e.g. cases/sweeps/beam_schemes.toml")
    w.add_argument("--device", help="override sweep.device")
    w.add_argument("--output", help="override sweep.output (directory of results.jsonl and runs/)")
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a case key for every point, over the grid (restricts an axis to one value)")
    w.add_argument("--dry-run", action="store_true", help="list the points and whether each is done")
    c = sub.add_parser("chart", help="charts (PNG) from results tables")
    c.add_argument("tables", nargs="+", help="results.jsonl files written by sweep")
    c.add_argument("--out", default="docs/figures", help="output directory (default docs/figures)")
    c.add_argument("--markdown", action="store_true", help="also print a Markdown table of every row")
    v = sub.add_parser("render", help="off-screen picture of a snapshot field")
    v.add_argument("files", nargs="+", help="run file(s); several give one panel row each")
    v.add_argument("--field", default="sigma_xx", choices=FIELDS, help="snapshot field (default sigma_xx)")
    v.add_argument("--time", type=float, default=0.0, help="time [s]; the nearest snapshot is used")
    v.add_argument("--out", required=True, help="PNG file")
    v.add_argument("--backend", default="auto", choices=("auto", "pyvista", "matplotlib"))
    v.add_argument("--clim", type=float, nargs=2, metavar=("MIN", "MAX"), help="colour scale limits")
    k = sub.add_parser("stability", help="stability detectors over a run file")
    k.add_argument("file")
    k.add_argument("--json", action="store_true")
    return p


def _sweep(args) -> int:
    from .case import parse_overrides
    from .sweep import TABLE, load_spec, point_key, points, read_table, run_sweep

    spec = load_spec(args.spec, parse_overrides(args.overrides))
    if args.device:
        spec["device"] = args.device
    if args.output:
        from pathlib import Path

        spec["output"] = Path(args.output)
    if args.dry_run:
        done = {r["key"] for r in read_table(spec["output"] / TABLE)}
        for p in points(spec):
            print(("done " if point_key(p) in done else "todo ") + point_key(p))
        return 0
    rows = run_sweep(spec)
    print(f"{len(rows)} rows in {spec['output'] / TABLE}")
    return 0


def _stability(args) -> int:
    import json

    from .stability import assess_file

    a = assess_file(args.file)
    if args.json:
        print(json.dumps(a.to_dict(), indent=2, default=float))
    else:
        for f in a.findings:
            when = "" if f.time is None else f" at t = {f.time * 1e3:.4g} ms"
            print(f"{'FAIL' if f.failed else 'ok  '} {f.detector:18s} {f.value:12.4g} (threshold {f.threshold:g}){when}"
                  f"  {f.detail}")
        print("healthy" if a.healthy else f"failed ({', '.join(a.failed_detectors)}), first at "
              f"t = {a.failure_time * 1e3:.4g} ms" if a.failure_time is not None else "failed")
    return 0 if a.healthy else 4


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
        if args.command in ("render", "stability"):
            from pathlib import Path

            for f in getattr(args, "files", None) or [args.file]:
                if not Path(f).is_file():
                    raise CaseError(f"file not found: {f}")
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "chart":
            from .charts import chart_tables, summary_table

            for path in chart_tables(args.tables, args.out):
                print(path)
            if args.markdown:
                print(summary_table(args.tables))
            return 0
        if args.command == "render":
            from .render import render

            used = render(args.files, args.field, args.time, args.out, clim=args.clim, backend=args.backend)
            print(f"{args.out} ({used})")
            return 0
        if args.command == "stability":
            return _stability(args)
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
