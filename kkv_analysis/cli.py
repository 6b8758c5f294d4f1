"""Command-line interface: ``kkv run STUDY.toml [--quick] [--output DIR]``.

Runs a study end to end and writes ``<study>.pdf``, ``<study>.json`` and the
sampled signals (``<study>-signals/*.csv``) into DIR (default ``reports/``).
Progress goes to stderr. Exit codes: 0 success (the study ran; individual
runs may still end with a diagnosis, which the report states), 2 bad input
(file, key or value), 1 any other failure.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import ConfigError, ParameterError, ReportError

__all__ = ["main"]


class _Progress:
    """Progress on stderr: one rewritten line on a terminal, else every 10 %."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.tty = stream.isatty()
        self.last = {}

    def __call__(self, name: str, k: int, n: int, t: float, t_final: float) -> None:
        frac = t / t_final if t_final else 1.0
        if self.tty:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r[{k + 1}/{n}] {name[:40]:<40} |{bar:<30}| {t:6.2f}/{t_final:g} s")
            if frac >= 1.0:
                self.stream.write("\n")
            self.stream.flush()
            return
        decile = int(10 * frac)
        if self.last.get(k, -1) < decile:
            self.last[k] = decile
            self.stream.write(f"[{k + 1}/{n}] {name}: t = {t:.2f} / {t_final:g} s\n")
            self.stream.flush()


def cmd_run(args: argparse.Namespace) -> int:
    from .report import write_json
    from .report.jsonio import to_jsonable
    from .studies import load_study

    study_path = Path(args.study)
    out_dir = Path(args.output)
    module, config, _raw = load_study(study_path)
    t0 = time.perf_counter()
    print(f"kkv: running {study_path} ({'quick' if args.quick else 'full'}) -> {out_dir}/", file=sys.stderr)
    result = module.run(config, quick=args.quick, progress=_Progress())
    stem = study_path.stem
    pdf = out_dir / f"{stem}.pdf"
    json_path = out_dir / f"{stem}.json"
    public = {k: v for k, v in result.items() if not k.startswith("_")}
    to_jsonable(public)  # fail before writing anything if the result cannot be saved
    module.render(result, pdf)
    write_json(json_path, public)
    if hasattr(module, "write_signals") and "_signals" in result:
        sig_dir = out_dir / f"{stem}-signals"
        module.write_signals(result, sig_dir)
    for r in result.get("runs", []):
        print(f"  {r['name']}: {r['outcome']}", file=sys.stderr)
    print(f"kkv: wrote {pdf} and {json_path} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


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
    p_run.set_defaults(func=cmd_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ParameterError, FileNotFoundError) as exc:
        print(f"kkv: error: {exc}", file=sys.stderr)
        return 2
    except ReportError as exc:
        print(f"kkv: report error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
