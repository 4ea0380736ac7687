"""The `mdo` command.

Each sub-command lives in the module that owns its logic; this file only
wires argparse to them, so that a bad argument never shows a traceback.
"""
from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading


from mdo.blas_threads import limit_blas_threads
from mdo.errors import InputError


def _add_fmu_commands(sub: argparse._SubParsersAction) -> None:
    fmu = sub.add_parser("fmu", help="build or inspect FMUs")
    fsub = fmu.add_subparsers(dest="fmu_command", required=True)
    b = fsub.add_parser("build", help="build the platform's FMUs from their C sources (skips up-to-date ones)")
    b.add_argument("sources", nargs="*", help="FMU source folders with a build.json "
                   "(default: every one under the repository's fmus/)")
    b.add_argument("--out", help="folder for the .fmu files (default: the parent of each source folder)")
    b.add_argument("--force", action="store_true", help="rebuild even if the sources did not change")
    b.set_defaults(func=_fmu_build)
    i = fsub.add_parser("info", help="list the variables, units, capabilities and platforms of an FMU")
    i.add_argument("file")
    i.set_defaults(func=_fmu_info)


def _fmu_build(args: argparse.Namespace) -> int:
    from mdo.fmu.build import build_all, build_dir

    if not args.sources:
        build_all(force=args.force)
        return 0
    for src in args.sources:
        for path in build_dir(src, args.out, force=args.force):
            logging.getLogger("mdo.fmu.build").info("FMU ready: %s", path)
    return 0


def _fmu_info(args: argparse.Namespace) -> int:
    from mdo.fmu import describe_fmu

    print(describe_fmu(args.file))
    return 0


def _add_study_commands(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser("run", help="run a study: first guesses, NLP, certification, results")
    r.add_argument("study", help="the study's YAML file")
    r.add_argument("--strategy", default="all", choices=("heuristic", "aidea", "random", "all"),
                   help="which first-guess strategy to run (default: every one the study has)")
    r.add_argument("--runs", type=_positive, help="runs of aidea / random (default: the study's)")
    r.add_argument("--seed", type=_non_negative, help="base seed of aidea / random runs (default: the study's)")
    _add_execution_args(r, "run", "runs")
    r.set_defaults(func=_run)
    c = sub.add_parser("check", help="validate a study and print it resolved (units converted)")
    c.add_argument("study")
    c.set_defaults(func=_check)
    n = sub.add_parser("n2", help="write the N2 diagram of a study's coupled model")
    n.add_argument("study")
    n.add_argument("-o", "--output", default="n2.html", help="HTML file to write (default n2.html)")
    n.add_argument("--mode", default="multiple", choices=("multiple", "single"))
    n.set_defaults(func=_n2)
    p = sub.add_parser("plot", help="make the figures of a results directory")
    p.add_argument("results")
    p.set_defaults(func=_plot)
    t = sub.add_parser("report", help="print the tables of a results directory")
    t.add_argument("results")
    t.set_defaults(func=_report)
    tr = sub.add_parser("trade", help="run a trade study: the study re-optimised at every point of its trade "
                                      "section")
    tr.add_argument("study", help="the study's YAML file (with a trade: section)")
    _add_execution_args(tr, "trade", "points")
    tr.set_defaults(func=_trade)


def _add_execution_args(p: argparse.ArgumentParser, command: str, items: str) -> None:
    """--workers, --executor, --out and --resume, shared by `mdo run` (runs) and `mdo trade` (points)."""
    p.add_argument("--workers", type=_positive, default=1, help=f"local processes working on {items} side by side")
    p.add_argument("--executor", default="local", choices=("local", "mpi"),
                   help="local processes, or the ranks of an MPI job (mpiexec -n N python -m mpi4py.futures "
                        f"-m mdo.cli {command} STUDY --executor mpi)")
    p.add_argument("--out", help="results directory (default: the study's outputs.dir)")
    p.add_argument("--resume", action="store_true", help=f"keep the finished {items} of --out and do the rest")


def _positive(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"a whole number >= 1 expected, found {text}")
    return v


def _non_negative(text: str) -> int:
    v = int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"a whole number >= 0 expected, found {text}")
    return v


def _run(args: argparse.Namespace) -> int:
    from mdo.study import load
    from mdo.study.plots import plot_results
    from mdo.study.runner import run_study, table_md

    study = load(args.study)
    strategies = None if args.strategy == "all" else [args.strategy]
    out = args.out or study.outputs.dir
    summary = run_study(study, strategies=strategies, runs=args.runs, seed=args.seed, workers=args.workers,
                        out=out, resume=args.resume, executor=args.executor)
    if study.outputs.n2:
        _write_n2(study, os.path.join(out, "n2.html"))
    plot_results(out)
    print(table_md(summary))
    print(f"results in {out}")
    return 130 if summary.get("interrupted") else 0


def _trade(args: argparse.Namespace) -> int:
    from mdo.study import load
    from mdo.study.trade import run_trade, table_md

    study = load(args.study)
    summary = run_trade(study, workers=args.workers, executor=args.executor, out=args.out, resume=args.resume)
    print(table_md(summary))
    print(f"results in {args.out or study.outputs.dir}")
    return 130 if summary.get("interrupted") else 0


def _check(args: argparse.Namespace) -> int:
    from mdo.study import load
    from mdo.study.schema import describe

    print(describe(load(args.study)))
    return 0


def _write_n2(study, path: str, mode: str = "multiple") -> None:
    import openmdao.api as om

    prob, _ = study.build(mode, driver=False)
    prob.final_setup()
    om.n2(prob, outfile=path, show_browser=False, display_in_notebook=False)
    logging.getLogger("mdo.cli").info("N2 written to %s", path)


def _n2(args: argparse.Namespace) -> int:
    from mdo.study import load

    _write_n2(load(args.study), args.output, args.mode)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from mdo.study.plots import plot_results

    for f in plot_results(_results_dir(args.results)):
        print(f)
    return 0


def _report(args: argparse.Namespace) -> int:
    from mdo.study import load
    from mdo.study.results import ResultsDir
    from mdo.study.runner import table_md, write_summary

    d = _results_dir(args.results)
    print(table_md(write_summary(load(os.path.join(d, "study.yaml")), ResultsDir(d))))
    return 0


def _results_dir(path: str) -> str:
    if not os.path.isfile(os.path.join(path, "study.json")):
        raise InputError(f"{path} is not a results directory (it has no study.json)", key="results")
    return path


def build_parser() -> argparse.ArgumentParser:
    from mdo import __version__

    parser = argparse.ArgumentParser(prog="mdo", description="Spaceplane vehicle-trajectory MDO platform")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("--version", action="version", version=f"mdo {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_study_commands(sub)
    _add_fmu_commands(sub)
    return parser


def _terminated(signum, frame):
    # SIGTERM (kill, a batch system's time limit) leaves through the normal clean-up, as Ctrl-C does:
    # atexit and finalizers free the FMU instances and delete their unzip folders.
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    limit_blas_threads()  # the platform's own work from here on (mdo.blas_threads)
    if "OPENMDAO_WORKDIR" not in os.environ:
        # OpenMDAO's per-problem folders (coloring files) would otherwise land in the user's working directory
        import atexit
        import shutil
        import tempfile

        os.environ["OPENMDAO_WORKDIR"] = tempfile.mkdtemp(prefix="mdo-openmdao-")
        atexit.register(shutil.rmtree, os.environ["OPENMDAO_WORKDIR"], True)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    if not args.verbose and args.command != "fmu":
        from mdo.quiet import quiet_framework_warnings

        quiet_framework_warnings()
        os.environ["MDO_QUIET"] = "1"  # for the worker processes of a study run
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"mdo: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mdo: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `mdo check ... | head`: the reader has what it wanted
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
