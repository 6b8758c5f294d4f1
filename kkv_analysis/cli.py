"""Command-line interface: ``kkv run STUDY.toml [--quick] [--output DIR] [--scheduler ADDR]``, ``kkv compare
A.json B.json [...]``, ``kkv render``, ``list``, ``keys`` and ``describe`` (also ``python -m kkv_analysis``).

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
    say = _say(args)
    say(f"kkv: running {study_path} ({'quick' if args.quick else 'full'}) -> {out_dir}/")
    progress = None if args.quiet else ConsoleProgress()
    try:
        result, written = run_study(module, config, study_path, out_dir, quick=args.quick, progress=progress,
                                    scheduler=scheduler)
    finally:
        if progress is not None:
            progress.close()  # no bar left open under the summary or the error message
    summary = hooks_of(module).summary_lines
    lines = summary(result) if summary is not None else []  # a study without the hook prints no lines
    for line in lines:
        say(line)
    say(f"kkv: finished in {time.perf_counter() - t0:.1f} s; wrote into {out_dir}/:")
    for p in written:
        say(f"  {p.name}")
    for name in getattr(result, "also_written", ()):  # the overview: the files of the studies it ran
        say(f"  {name}")
    missing = getattr(result, "missing", None) if not isinstance(result, dict) else result.get("missing")
    return 1 if missing else 0


def _say(args: argparse.Namespace):
    """``print`` to stderr, or nothing under ``--quiet`` (errors are printed either way, by :func:`main`)."""
    if getattr(args, "quiet", False):
        return lambda line: None
    return lambda line: print(line, file=sys.stderr)


def cmd_compare(args: argparse.Namespace) -> int:
    from .studies.run_comparison.study import compare, write_comparison

    labels = None
    if args.labels is not None:
        labels = [x.strip() for x in args.labels.split(",")]
    result = compare([Path(p) for p in args.results], labels)
    written = write_comparison(result, Path(args.output), args.name)
    say = _say(args)
    for line in _comparison_lines(result):
        say(line)
    say(f"kkv: wrote into {args.output}/:")
    for p in written:
        say(f"  {p.name}")
    return 0


def _comparison_lines(result) -> list[str]:
    """The console's summary of a comparison: the settings that differ and the changed verdicts and metrics."""
    labs = result.labels
    out = [f"kkv: compared {', '.join(labs)} (reference {labs[0]})"]
    for s in result.settings:
        out.append(f"  setting {s.key} ({s.run}): {' -> '.join(s.values)}")
    for v in result.verdicts:
        if v.changed:
            out.append(f"  verdict {v.id}: {' -> '.join(v.verdicts)}")
    for i in range(1, len(labs)):
        changed = result.changed_metrics(i)
        out.append(f"  {labs[i]}: {len(changed)} of {len(result.metrics)} metrics change")
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kkv",
        description="kkv-analysis: run the studies of Ning et al. (2023) and write their PDF reports.",
    )
    parser.add_argument("-V", "--version", action="version", version=f"kkv-analysis {_version()}")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing but errors on stderr (no progress, no summary, no list of files)")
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
        help="render the PDF report again from a saved <study>.json (or a comparison.json of kkv compare)",
        description="Read a study result saved by 'kkv run' (<study>.json, with its <study>-signals/ folder "
        "where the study keeps one) and write its PDF report again, without running anything.",
    )
    p_render.add_argument("result", help="path to a <study>.json written by 'kkv run'")
    p_render.add_argument("--pdf", default=None, metavar="FILE",
                          help="the PDF to write (default: beside the JSON, with the same stem)")
    p_render.set_defaults(func=cmd_render)
    p_cmp = sub.add_parser(
        "compare", help="compare saved paper-study runs: every metric and verdict, overlaid signals, a PDF",
        description="Compare two or more results of the paper-reproduction study saved by 'kkv run' (the "
        "<study>.json files, each with its <study>-signals/ folder): the settings that differ, every metric of "
        "every run and axis with its change from the first file (the reference), each verdict, and the signals "
        "overlaid. Writes <name>.pdf and <name>.json into the output directory; nothing is re-run.")
    p_cmp.add_argument("results", nargs="+", metavar="RESULT.json", help="two or more result files; the first is the "
                       "reference")
    p_cmp.add_argument("--output", default="reports", metavar="DIR", help="output directory (default: reports/)")
    p_cmp.add_argument("--name", default="comparison", metavar="STEM",
                       help="file stem of the outputs (default: comparison -> comparison.pdf, comparison.json)")
    p_cmp.add_argument("--labels", default=None, metavar="A,B,...",
                       help="comma-separated names of the inputs (default: the files' stems, else their folders)")
    p_cmp.set_defaults(func=cmd_compare)
    p_list = sub.add_parser("list", help="list the study kinds and the study files shipped",
                            description="List the study kinds, and the study files in ./studies (or the "
                            "repository's studies/ folder).")
    p_list.set_defaults(func=cmd_list)
    p_keys = sub.add_parser("keys", help="every key of a study kind: type, unit, default, domain, meaning",
                            description="Print every key a study file of KIND takes, with its type, unit, "
                            "default, domain and meaning (the paper's equation where it has one).")
    p_keys.add_argument("kind", nargs="?", default=None,
                        help="a study kind (see 'kkv list'); omitted: the kinds are listed")
    p_keys.add_argument("--wide", action="store_true", help="one line per key, however wide the terminal")
    form = p_keys.add_mutually_exclusive_group()
    form.add_argument("--markdown", action="store_true", help="the reference page of every kind, as Markdown")
    form.add_argument("--schema", action="store_true", help="a JSON Schema of KIND's study files, for editors")
    p_keys.set_defaults(func=cmd_keys)
    p_desc = sub.add_parser("describe", help="every key of a study file, with the values the file sets",
                            description="Read a study file and print every key of its kind, marking the values "
                            "the file sets.")
    p_desc.add_argument("study", help="path to a study TOML file")
    p_desc.add_argument("--wide", action="store_true", help="one line per key, however wide the terminal")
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

    print("\n".join(_list_kinds(terminal_width())))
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


#: The narrowest last column a table keeps when it is wrapped to the terminal, and the narrowest the columns
#: between the key and the last are cut to (characters; a cut cell ends in "…", ``--wide`` shows it whole).
MIN_LAST_COLUMN = 20
MIN_COLUMN = 7
#: The indent of a key's facts under it when the terminal is too narrow for the table (:func:`_key_records`).
STACKED_INDENT = 4


def terminal_width() -> int | None:
    """The width to fit a table to: ``$COLUMNS`` when set, else the terminal's width when stdout is one; ``None``
    (one line per row, for ``grep`` and scripts) when the output goes to a file or a pipe."""
    import os
    import shutil

    if not os.environ.get("COLUMNS") and not sys.stdout.isatty():
        return None
    return shutil.get_terminal_size((80, 24)).columns


def _key_lines(rows, values=None, width: int | None = None) -> list[str]:
    """The key table as lines: the columns padded, the last one (the meaning, or the file's values)
    wrapped to fit ``width`` characters (``None``: one line per key, however long)."""
    import textwrap

    head = ["key", "type", "unit", "default", "domain", "meaning"] + (["in this file"] if values is not None else [])
    table = [head] + [[k.key, k.type, k.unit, k.default, k.domain, k.doc]
                      + ([values.get(k.key, "")] if values is not None else []) for k in rows]
    widths = [max(len(r[0]) for r in table)] + [min(max(len(r[c]) for r in table), 40) for c in range(1, len(head) - 1)]
    if width is not None:
        # the widest column gives way first, each down to its least width; a key is never cut (it is what a
        # study file spells)
        least = [max(len(r[0]) for r in table)] + [MIN_COLUMN] * (len(widths) - 1)
        while sum(widths) + 2 * len(widths) + MIN_LAST_COLUMN > width:
            j = max(range(len(widths)), key=lambda c: widths[c] - least[c])
            if widths[j] <= least[j]:
                break
            widths[j] -= 1
    indent = sum(widths) + 2 * len(widths)
    if width is not None and indent + MIN_LAST_COLUMN > width:
        return _key_records(head, table[1:], width)
    last_width = None if width is None else max(MIN_LAST_COLUMN, width - indent)
    lines = []
    for r in table:
        cells = [c[:w - 1] + "…" if len(c) > w else c for c, w in zip(r[:-1], widths)]
        lead = "  ".join(c.ljust(w) for c, w in zip(cells, widths)) + "  "
        if last_width is None or len(r[-1]) <= last_width:
            lines.append(lead + r[-1])
            continue
        parts = textwrap.wrap(r[-1], last_width) or [""]
        lines.append(lead + parts[0])
        lines.extend(" " * indent + p for p in parts[1:])
    return lines


def _key_records(head: list[str], rows: list[list[str]], width: int) -> list[str]:
    """The key table for a terminal too narrow for its columns (a long key): one record per key, the key on its
    own line and under it, indented and wrapped to ``width``, its type, unit, default and domain, its meaning
    and (``kkv describe``) the value the file sets; nothing is cut."""
    import textwrap

    pad = " " * STACKED_INDENT
    lines = []
    for r in rows:
        lines.append(r[0])
        facts = "; ".join(f"{h} {v}" for h, v in zip(head[1:5], r[1:5]) if v)
        for text in (facts, r[5], *([f"in this file: {r[6]}"] if len(r) > 6 and r[6] else [])):
            lines.extend(textwrap.wrap(text, width, initial_indent=pad, subsequent_indent=pad))
    return lines


def _list_kinds(width: int | None = None) -> list[str]:
    """The study kinds and what each does, the text wrapped to ``width`` characters (``None``: one line each)."""
    import textwrap

    from .studies.keys import KINDS_TEXT

    lines = ["study kinds (kkv keys KIND prints the keys of one):"]
    for k, t in KINDS_TEXT.items():
        lead = f"  {k:<20} "
        parts = [t] if width is None else textwrap.wrap(t, max(MIN_LAST_COLUMN, width - len(lead)))
        lines.append(lead + parts[0])
        lines.extend(" " * len(lead) + p for p in parts[1:])
    return lines


def cmd_keys(args: argparse.Namespace) -> int:
    import json

    from .studies.keys import KINDS_TEXT, json_schema, keys_of, markdown

    if args.markdown:
        print(markdown())
        return 0
    if args.kind is None and not args.schema:
        print("\n".join(_list_kinds(None if args.wide else terminal_width())))
        return 0
    if args.kind is None or args.kind not in KINDS_TEXT:
        print(f"kkv: error: keys: KIND must be one of {', '.join(KINDS_TEXT)}; got {args.kind!r}", file=sys.stderr)
        return 2
    if args.schema:
        print(json.dumps(json_schema(args.kind), indent=2, sort_keys=True))
        return 0
    print("\n".join(_key_lines(keys_of(args.kind), width=None if args.wide else terminal_width())))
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
    import textwrap

    width = None if args.wide else terminal_width()
    intro = f"{path}: a {kind} study; every key of its kind, with the values this file sets (\"in this file\")"
    print(intro if width is None else "\n".join(textwrap.wrap(intro, width)))
    print("\n".join(_key_lines(keys_of(kind), values, width=width)))
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from .studies import render_saved

    from .report.typed import read_result_json

    path = Path(args.result)
    if read_result_json(path).get("kind") == "run_comparison":  # kkv compare's JSON: not a study's result
        from .studies.run_comparison.study import load_comparison, render

        target = Path(args.pdf) if args.pdf is not None else path.with_suffix(".pdf")
        if target.resolve() == path.resolve():
            raise ResultFileError(f"--pdf {target} is the result file itself; give another name for the PDF")
        pdf = render(load_comparison(path), target)
    else:
        pdf = render_saved(path, args.pdf)
    _say(args)(f"kkv: rendered {pdf}")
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
