"""Command line (also ``python -m warpsph``)::

    warpsph --version
    warpsph run CASE [--device cpu|cuda|cuda:N] [--set k=v ...] [--out FILE] [--overwrite] [--no-graph]
                [--allow-outside-hooks] [--no-size-check]
    warpsph run --resume FILE [--device ...] [--set time.end=...] [--no-size-check]
    warpsph report FILE [--json]
    warpsph plot FILE [--out PNG]
    warpsph view FILE [--field F] [--out GIF] [--solid]
    warpsph export FILE --vtk DIR
    warpsph sweep SPEC [--device D] [--output DIR] [--set k=v ...] [--dry-run] [--workers N | --scheduler ADDRESS]
    warpsph chart TABLE... [--out DIR] [--prefix P] [--device-name NAME] [--markdown]
    warpsph render FILE... [--field NAME] [--time T] --out PNG [--solid]
    warpsph stability FILE [--json]

Exit codes: 0 done; 2 bad input (case, device or file, an --out that may not be written, a run
too big for the machine: one ``warpsph: error:`` line per problem, all at once); 3 the run failed
(guard diagnostic on stderr, ``status`` in the file) or a write to the run file failed (a full disk:
the file keeps its last intact checkpoint); 4 a stability detector failed (``stability``); 128 + signal number (130 SIGINT,
143 SIGTERM) interrupted after writing a checkpoint; 141 (128 + SIGPIPE) the reader of the
output went away (``warpsph report FILE | head -1``), silently.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import warp as wp

from warpsph.analysis.charts import chart_tables, summary_table
from warpsph.analysis.export import export_vtk
from warpsph.analysis.plot import plot_run
from warpsph.analysis.render import FIELDS, render
from warpsph.analysis.report import format_report, report, to_json
from warpsph.analysis.stability import assess_file
from warpsph.analysis.sweep import TABLE, dry_run, format_dry_run, load_spec, run_sweep
from warpsph.analysis.view import view
from warpsph.runtime.case import load_case, parse_overrides
from warpsph.runtime.output import WriteFailed, check_run_file
from warpsph.runtime.runner import device_problems, resume, run
from warpsph.schema import CaseError
from warpsph.version import __version__

EXIT_BAD_INPUT = 2
EXIT_FAILED = 3
EXIT_UNHEALTHY = 4
EXIT_BROKEN_PIPE = 128 + 13  # SIGPIPE, what a shell reports for a writer whose reader went away

#: the name on the package index; the import package is ``warpsph`` (``warpsph`` on the index is
#: another project's), pyproject.toml's [project] name
DISTRIBUTION = "warpsph-solids"
#: ``warpsph chart``'s default output directory, relative to the current directory: outside the
#: repository's docs/figures, whose committed charts a run of the command must not overwrite
CHART_DIR = "charts"


def version_text() -> str:
    return f"warpsph {__version__} (distribution {DISTRIBUTION}, import package warpsph), Warp {wp.config.version}"


class _Version(argparse.Action):
    """``--version``: print :func:`version_text` as it is (argparse's own action rewraps it) and exit."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


def _parser():

    p = argparse.ArgumentParser(prog="warpsph", description="SPH for elastic structures on NVIDIA Warp")
    p.add_argument("--version", action=_Version, help="print the version of warpsph and of Warp, and exit")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a case file, or continue a run with --resume")
    r.add_argument("case", nargs="?", help="case file (TOML), e.g. cases/beam.toml")
    r.add_argument("--resume", metavar="FILE", help="continue the run in FILE from its last checkpoint")
    r.add_argument("--device", help="cpu (default; with --resume: the run's device), cuda or cuda:N")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a case key; the value is a TOML literal, a bare word is a string")
    r.add_argument("--out", help="output HDF5 file (default out/<case name>.h5); an unfinished run there is "
                                 "replaced, a finished run or another file only with --overwrite, the case file and "
                                 "its hooks file never")
    r.add_argument("--overwrite", action="store_true", help="replace a finished run or another file at --out")
    r.add_argument("--no-graph", action="store_true", help="launch kernels one by one on CUDA (no CUDA graph)")
    r.add_argument("--allow-outside-hooks", action="store_true",
                   help="accept a case.hooks file outside the case file's folder (it is code that runs)")
    r.add_argument("--no-size-check", action="store_true",
                   help="run even where the memory, file size or step count estimate is beyond the machine")
    q = sub.add_parser("report", help="what a run file measured, against which reference, and what it could not "
                                      "(beam: period and amplitude against thin-plate theory; wedge: pressures "
                                      "against Wagner; rings: what the file holds)")
    q.add_argument("file")
    q.add_argument("--json", action="store_true", help="print every figure as JSON (null where not measured)")
    o = sub.add_parser("plot", help="probe histories of a run file as a PNG, with the scene's references")
    o.add_argument("file")
    o.add_argument("--out", metavar="PNG", help="PNG file (default: FILE with its suffix replaced by _probes.png)")
    i = sub.add_parser("view", help="the snapshots of a run file: a window with a time slider, or an animation")
    i.add_argument("file")
    i.add_argument("--field", default="sigma_xx", choices=FIELDS, help="snapshot field (default sigma_xx)")
    i.add_argument("--out", metavar="ANIM", help="write the animation (GIF) here instead of opening a window "
                                                  "(without a display: FILE's name with _<field>.gif)")
    i.add_argument("--solid", action="store_true", help="solid particles only (the wedge's plate without the water)")
    e = sub.add_parser("export", help="export the snapshots of a run file for ParaView")
    e.add_argument("file")
    e.add_argument("--vtk", required=True, metavar="DIR", help="directory for the .vtp files and the .pvd index")
    w = sub.add_parser("sweep", help="run a grid of cases (resumable) into one results table")
    w.add_argument("spec", help="sweep file (TOML), e.g. cases/sweeps/beam_schemes.toml")
    w.add_argument("--device", help="override sweep.device")
    w.add_argument("--output", help="override sweep.output (directory of results.jsonl and runs/)")
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a case key for every point, over the grid (restricts an axis to one value)")
    w.add_argument("--dry-run", action="store_true",
                   help="list the points, whether each is done, and an estimate of what the rest cost")
    d = w.add_mutually_exclusive_group()
    d.add_argument("--workers", type=int, metavar="N",
                   help="run the points on a local Dask cluster of N worker processes (one per GPU with dask-cuda "
                        "and a CUDA device); needs the sweep extra")
    d.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the points on the workers of a running Dask scheduler (e.g. tcp://host:8786, one "
                        "started by dask-jobqueue on SLURM or PBS); needs the sweep extra")
    c = sub.add_parser("chart", help="charts (PNG) from results tables")
    c.add_argument("tables", nargs="+", help="results.jsonl files written by sweep, or validation/beam/accuracy.py tables")
    c.add_argument("--out", default=CHART_DIR,
                   help=f"output directory (default ./{CHART_DIR} in the current directory; the repository's "
                        "figures are in docs/figures)")
    c.add_argument("--prefix", help="file name prefix (default: the table's name and '_': its file name, or for "
                                    "a sweep's results.jsonl its directory's; with several tables it goes in front "
                                    "of each table's name)")
    c.add_argument("--device-name", help="device name for rows that record none (e.g. \"NVIDIA H100 80GB HBM3\")")
    c.add_argument("--markdown", action="store_true", help="also print a Markdown table of every row")
    v = sub.add_parser("render", help="off-screen picture of a snapshot field")
    v.add_argument("files", nargs="+", help="run file(s); several give one panel row each")
    v.add_argument("--field", default="sigma_xx", choices=FIELDS, help="snapshot field (default sigma_xx)")
    v.add_argument("--time", type=float, help="time [s] within the run's snapshots, the nearest snapshot is "
                                              "drawn (default: the last snapshot)")
    v.add_argument("--out", required=True, help="PNG file")
    v.add_argument("--backend", default="auto", choices=("auto", "pyvista", "matplotlib"))
    v.add_argument("--clim", type=float, nargs=2, metavar=("MIN", "MAX"), help="colour scale limits")
    v.add_argument("--solid", action="store_true", help="solid particles only (the wedge's plate without the water)")
    k = sub.add_parser("stability", help="stability detectors over a run file")
    k.add_argument("file")
    k.add_argument("--json", action="store_true")
    return p


def _run(args) -> int:

    if bool(args.case) == bool(args.resume):
        raise CaseError("run: give either a case file or --resume FILE")
    if args.resume and (args.out or args.overwrite):
        raise CaseError("--out, --overwrite: a resumed run continues its own file; drop them")
    problems = []
    overrides = parse_overrides(args.overrides, problems)
    graph = False if args.no_graph else None
    if args.resume:  # it checks the overrides and the device against the run file, with these problems
        result = resume(args.resume, device=args.device, overrides=overrides, use_graph=graph, problems=problems,
                        size_check=not args.no_size_check)
    else:
        try:
            case = load_case(args.case, overrides, allow_outside_hooks=args.allow_outside_hooks)
        except CaseError as exc:
            problems += exc.problems
        problems += device_problems(args.device or "cpu")
        if problems:
            raise CaseError(problems)
        result = run(case, device=args.device or "cpu", out=args.out, use_graph=graph, overwrite=args.overwrite,
                     size_check=not args.no_size_check)
    if result.signal:
        return 128 + result.signal
    return 0 if result.status == "ok" else EXIT_FAILED


def _report(args) -> int:

    check_run_file(args.file, "report")
    m = report(args.file)
    print(to_json(m) if args.json else format_report(m))
    return 0


def _plot(args) -> int:

    print(plot_run(args.file, args.out))
    return 0


def _view(args) -> int:

    out = view(args.file, field=args.field, out=args.out, solid=args.solid)
    if out is not None:
        print(out)
    return 0


def _export(args) -> int:

    check_run_file(args.file, "export", probes=False)
    pvd = export_vtk(args.file, args.vtk)
    print(f"wrote {pvd}", file=sys.stderr)
    return 0


def _sweep(args) -> int:

    spec = load_spec(args.spec, parse_overrides(args.overrides))
    if args.device:
        spec["device"] = args.device
    if args.output:
        spec["output"] = Path(args.output)
    if args.dry_run:
        if problems := device_problems(spec["device"]):  # refused as the sweep itself would refuse it
            raise CaseError(problems)
        print(format_dry_run(dry_run(spec), spec["device"]))
        return 0
    rows = run_sweep(spec, workers=args.workers, scheduler=args.scheduler)
    print(f"{len(rows)} rows in {spec['output'] / TABLE}")
    return 0


def _stability(args) -> int:

    check_run_file(args.file, "stability")
    a = assess_file(args.file)
    if args.json:
        print(to_json(a.to_dict()))
    else:
        for f in a.findings:
            when = "" if f.time is None else f" at t = {f.time * 1e3:.4g} ms"
            if not f.applicable:
                print(f"n/a  {f.detector:18s} ({f.detail})")
                continue
            print(f"{'FAIL' if f.failed else 'ok  '} {f.detector:18s} {f.value:12.4g} (threshold {f.threshold:g}){when}"
                  f"  {f.detail}")
        na = f" ({len(a.not_applicable)} detector(s) n/a)" if a.not_applicable else ""
        if a.healthy:
            print("healthy" + na)
        else:
            first = "" if a.failure_time is None else f", first at t = {a.failure_time * 1e3:.4g} ms"
            print(f"failed ({', '.join(a.failed_detectors)}){first}{na}")
    return 0 if a.healthy else EXIT_UNHEALTHY


def _files_exist(files):

    missing = [f"file not found: {f}" for f in files if not Path(f).is_file()]
    if missing:
        raise CaseError(missing)


def _chart(args) -> int:

    _files_exist(args.tables)
    skipped = []
    written = chart_tables(args.tables, args.out, args.prefix, args.device_name, skipped)
    for table, chart, why in skipped:
        print(f"skipped {chart} of {table}: {why}", file=sys.stderr)
    if not written and not args.markdown:

        raise CaseError(f"chart: nothing to draw from {', '.join(args.tables)} (no rows that any chart reads)")
    for path in written:
        print(path)
    if args.markdown:
        print(summary_table(args.tables))
    return 0


def _render(args) -> int:

    for f in args.files:
        check_run_file(f, "render", probes=False)
    used = render(args.files, args.field, args.time, args.out, clim=args.clim, backend=args.backend, solid=args.solid)
    print(f"{args.out} ({used})")
    return 0


COMMANDS = {"run": _run, "report": _report, "plot": _plot, "view": _view, "export": _export, "sweep": _sweep,
            "chart": _chart, "render": _render, "stability": _stability}


def main(argv=None) -> int:
    try:
        args = _parser().parse_args(argv)
        try:
            code = COMMANDS[args.command](args)
            sys.stdout.flush()  # here, where a closed pipe is caught, not at the interpreter's exit
            return code
        except CaseError as exc:
            for line in exc.problems:
                print(f"warpsph: error: {line}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except WriteFailed as exc:
            print(f"warpsph: error: {exc}", file=sys.stderr)
            return EXIT_FAILED
        except KeyboardInterrupt:
            print("warpsph: interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:
            raise
        except OSError as exc:
            print(f"warpsph: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    except BrokenPipeError:
        # the reader of stdout went away (``| head``): stop quietly; stdout goes to /dev/null so that the
        # interpreter's last flush of what is still buffered does not fail again
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
