"""Command-line interface: ``kkv run STUDY.toml [--quick] [--output DIR] [--scheduler ADDR]``.

Runs a study end to end and writes ``<study>.pdf``, ``<study>.json`` and the
study's tables (the paper study's sampled signals ``<study>-signals/*.csv``,
the Monte Carlo study's ``<study>-samples.csv`` and resumable sample store
``<study>.sqlite``) into DIR (default ``reports/``). The output location is
checked before any work; the files of one run are written into a staging
folder and replaced together, with ``<study>.manifest.json`` naming the run
(:mod:`kkv_analysis.report.outputs`). ``--scheduler`` gives the
address of a running dask scheduler to studies that run on dask (the Monte
Carlo study; default: ``DASK_SCHEDULER_ADDRESS``, else a local cluster).
Progress goes to stderr. Exit codes: 0 success (the study ran; individual
runs may still end with a diagnosis, which the report states), 2 bad input
(file, key or value, or an unusable output location), 1 any other failure
(a damaged sample store, a cluster without workers) or an incomplete study (samples
missing: rerun to retry them), 130 interrupted (a resumable study resumes on
the next run).
"""

from __future__ import annotations

import argparse
import inspect
import sys
import time
from pathlib import Path

from .errors import (
    ClusterError,
    ConfigError,
    OutputError,
    ParameterError,
    ReportError,
    StoreIntegrityError,
)

from .progress import ConsoleProgress

__all__ = ["main"]


#: The CLI's progress (kept under its old name for callers of the previous versions).
_Progress = ConsoleProgress


def cmd_run(args: argparse.Namespace) -> int:
    from .studies import load_study
    from .studies.runner import run_study

    study_path = Path(args.study)
    out_dir = Path(args.output)
    module, config, _raw = load_study(study_path)
    scheduler = None
    if args.scheduler is not None:
        if "scheduler" in inspect.signature(module.run).parameters:
            from .montecarlo.runner import check_scheduler_address

            scheduler = check_scheduler_address(args.scheduler, "--scheduler")
        else:
            print(f"kkv: note: --scheduler is ignored by this study ({study_path.name} does not run on dask)", file=sys.stderr)
    t0 = time.perf_counter()
    print(f"kkv: running {study_path} ({'quick' if args.quick else 'full'}) -> {out_dir}/", file=sys.stderr)
    progress = ConsoleProgress()
    try:
        result, written = run_study(module, config, study_path, out_dir, quick=args.quick, progress=progress,
                                    scheduler=scheduler)
    finally:
        progress.close()  # no bar left open under the summary or the error message
    if hasattr(module, "summary_lines"):
        lines = module.summary_lines(result)
    else:
        lines = [f"  {r['name']}: {r['outcome']}" for r in result.get("runs", [])]
    for line in lines:
        print(line, file=sys.stderr)
    print(f"kkv: finished in {time.perf_counter() - t0:.1f} s; wrote into {out_dir}/:", file=sys.stderr)
    for p in written:
        print(f"  {p.name}", file=sys.stderr)
    missing = getattr(result, "missing", None) if not isinstance(result, dict) else result.get("missing")
    return 1 if missing else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kkv",
        description="kkv-analysis: run the studies of Ning et al. (2023) and write their PDF reports.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p_run = sub.add_parser(
        "run",
        help="run a study file end to end and write <study>.pdf and <study>.json",
        description="Run a study file (TOML, see studies/) and write <study>.pdf, <study>.json and "
        "<study>-signals/*.csv into the output directory.",
    )
    p_run.add_argument("study", help="path to a study TOML file, e.g. studies/paper_reproduction.toml")
    p_run.add_argument("--quick", action="store_true", help="short-horizon smoke version of the study")
    p_run.add_argument("--output", default="reports", metavar="DIR", help="output directory (default: reports/)")
    p_run.add_argument(
        "--scheduler", default=None, metavar="ADDR",
        help="dask scheduler address for studies that run on dask, e.g. tcp://host:8786 "
        "(default: $DASK_SCHEDULER_ADDRESS, else a local cluster)",
    )
    p_run.set_defaults(func=cmd_run)
    p_render = sub.add_parser(
        "render",
        help="render the PDF report again from a saved <study>.json",
        description="Read a study result saved by 'kkv run' (<study>.json, with its <study>-signals/ folder "
        "where the study keeps one) and write its PDF report again, without running anything.",
    )
    p_render.add_argument("result", help="path to a <study>.json written by 'kkv run'")
    p_render.add_argument("--pdf", default=None, metavar="FILE",
                          help="the PDF to write (default: beside the JSON, with the same stem)")
    p_render.set_defaults(func=cmd_render)
    return parser


def cmd_render(args: argparse.Namespace) -> int:
    from .studies import load_result, study_module

    path = Path(args.result)
    result = load_result(path)
    module = study_module(result.kind, path.name)
    pdf = Path(args.pdf) if args.pdf is not None else path.with_suffix(".pdf")
    module.render(result, pdf)
    print(f"kkv: rendered {pdf}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ParameterError, FileNotFoundError, OutputError) as exc:
        print(f"kkv: error: {exc}", file=sys.stderr)
        return 2
    except ReportError as exc:
        print(f"kkv: report error: {exc}", file=sys.stderr)
        return 1
    except StoreIntegrityError as exc:
        print(f"kkv: store error: {exc}", file=sys.stderr)
        return 1
    except ClusterError as exc:
        print(f"kkv: cluster error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\nkkv: interrupted; a resumable study continues where it stopped when run again", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
