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
(file, key or value, a result file ``kkv render`` cannot read back, or an unusable output location), 1 any other
failure (a damaged sample store, a full disk, a store another process holds, a cluster without workers) or an
incomplete study (samples
missing: rerun to retry them), 130 interrupted (a resumable study resumes on
the next run).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import (
    ClusterError,
    ConfigError,
    OutputError,
    ParameterError,
    ReportError,
    ResultFileError,
    StoreAccessError,
    StoreIntegrityError,
)

from .progress import ConsoleProgress

__all__ = ["main"]


#: The CLI's progress (kept under its old name for callers of the previous versions).
_Progress = ConsoleProgress


def cmd_run(args: argparse.Namespace) -> int:
    from .studies import load_study
    from .studies.protocol import hooks_of
    from .studies.runner import check_before_work, run_study

    study_path = Path(args.study)
    out_dir = Path(args.output)
    module, config, _raw = load_study(study_path)
    scheduler = None
    if args.scheduler is not None:
        if hooks_of(module).run_takes_scheduler:
            from .montecarlo.runner import check_scheduler_address

            scheduler = check_scheduler_address(args.scheduler, "--scheduler")
        else:
            print(f"kkv: note: --scheduler is ignored by this study ({study_path.name} does not run on dask)", file=sys.stderr)
    check_before_work(module, config, study_path, out_dir, quick=args.quick, scheduler=scheduler)
    t0 = time.perf_counter()
    print(f"kkv: running {study_path} ({'quick' if args.quick else 'full'}) -> {out_dir}/", file=sys.stderr)
    progress = ConsoleProgress()
    try:
        result, written = run_study(module, config, study_path, out_dir, quick=args.quick, progress=progress,
                                    scheduler=scheduler)
    finally:
        progress.close()  # no bar left open under the summary or the error message
    summary = hooks_of(module).summary_lines
    lines = summary(result) if summary is not None else []  # a study without the hook prints no lines
    for line in lines:
        print(line, file=sys.stderr)
    print(f"kkv: finished in {time.perf_counter() - t0:.1f} s; wrote into {out_dir}/:", file=sys.stderr)
    for p in written:
        print(f"  {p.name}", file=sys.stderr)
    for name in getattr(result, "also_written", ()):  # the overview: the files of the studies it ran
        print(f"  {name}", file=sys.stderr)
    missing = getattr(result, "missing", None) if not isinstance(result, dict) else result.get("missing")
    return 1 if missing else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kkv",
        description="kkv-analysis: run the studies of Ning et al. (2023) and write their PDF reports.",
    )
    parser.add_argument("--version", action="version", version=f"kkv-analysis {_version()}")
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
    p_list = sub.add_parser("list", help="list the study kinds and the study files shipped",
                            description="List the study kinds, and the study files in ./studies (or the "
                            "repository's studies/ folder).")
    p_list.set_defaults(func=cmd_list)
    p_keys = sub.add_parser("keys", help="every key of a study kind: type, unit, default, domain, meaning",
                            description="Print every key a study file of KIND takes, with its type, unit, "
                            "default, domain and meaning (the paper's equation where it has one).")
    p_keys.add_argument("kind", nargs="?", default=None, help="a study kind (see 'kkv list'); omit with --markdown")
    form = p_keys.add_mutually_exclusive_group()
    form.add_argument("--markdown", action="store_true", help="the reference page of every kind, as Markdown")
    form.add_argument("--schema", action="store_true", help="a JSON Schema of KIND's study files, for editors")
    p_keys.set_defaults(func=cmd_keys)
    p_desc = sub.add_parser("describe", help="every key of a study file, with the values the file sets",
                            description="Read a study file and print every key of its kind, marking the values "
                            "the file sets.")
    p_desc.add_argument("study", help="path to a study TOML file")
    p_desc.set_defaults(func=cmd_describe)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("kkv-analysis")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree that is not installed
        return "unknown (not installed)"


def _shipped_studies() -> list[Path]:
    here = Path("studies")
    if not here.is_dir():
        here = Path(__file__).resolve().parents[1] / "studies"
    return sorted(here.glob("*.toml")) if here.is_dir() else []


def cmd_list(args: argparse.Namespace) -> int:
    from .studies import read_toml
    from .studies.keys import KINDS_TEXT

    print("study kinds:")
    for kind, text in KINDS_TEXT.items():
        print(f"  {kind:<20} {text}")
    files = _shipped_studies()
    if files:
        print(f"study files ({files[0].parent}):")
    for f in files:
        try:
            kind = read_toml(f).get("study", {}).get("kind", "?")
        except (ConfigError, OSError):
            kind = "unreadable"
        print(f"  {f.name:<28} kind {kind}")
    return 0


def _key_lines(rows, values=None) -> list[str]:
    head = ["key", "type", "unit", "default", "domain", "meaning"] + (["in this file"] if values is not None else [])
    table = [head] + [[k.key, k.type, k.unit, k.default, k.domain, k.doc]
                      + ([values.get(k.key, "")] if values is not None else []) for k in rows]
    widths = [min(max(len(r[c]) for r in table), 40) for c in range(len(head) - 1)]
    return ["  ".join(cell.ljust(w) for cell, w in zip(r[:-1], widths)) + "  " + r[-1] for r in table]


def cmd_keys(args: argparse.Namespace) -> int:
    import json

    from .studies.keys import KINDS_TEXT, json_schema, keys_of, markdown

    if args.markdown:
        print(markdown())
        return 0
    if args.kind is None or args.kind not in KINDS_TEXT:
        print(f"kkv: error: keys: KIND must be one of {', '.join(KINDS_TEXT)}; got {args.kind!r}", file=sys.stderr)
        return 2
    if args.schema:
        print(json.dumps(json_schema(args.kind), indent=2, sort_keys=True))
        return 0
    print("\n".join(_key_lines(keys_of(args.kind))))
    return 0


def cmd_describe(args: argparse.Namespace) -> int:
    from .studies import load_study, read_toml
    from .studies.common import flatten
    from .studies.keys import keys_of

    path = Path(args.study)
    load_study(path)  # the file must be valid: errors name file, key, value and domain
    mapping = read_toml(path)
    kind = mapping["study"]["kind"]
    values = {k: str(v) for k, v in flatten(mapping)}
    print(f"{path}: a {kind} study; every key of its kind (the last column: the values this file sets)")
    print("\n".join(_key_lines(keys_of(kind), values)))
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from .studies import render_saved

    pdf = render_saved(Path(args.result), args.pdf)
    print(f"kkv: rendered {pdf}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ParameterError, FileNotFoundError, OutputError, ResultFileError) as exc:
        print(f"kkv: error: {exc}", file=sys.stderr)
        return 2
    except ReportError as exc:
        print(f"kkv: report error: {exc}", file=sys.stderr)
        return 1
    except (StoreIntegrityError, StoreAccessError) as exc:
        print(f"kkv: store error: {exc}", file=sys.stderr)
        return 1
    except ClusterError as exc:
        print(f"kkv: cluster error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. 'kkv keys margins | head': the reader left; not an error of ours
        import os

        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (Python's documented idiom for a closed pipe)
        return 0
    except KeyboardInterrupt:
        print("\nkkv: interrupted; a resumable study continues where it stopped when run again", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
