"""Compare saved paper-study runs: ``kkv compare A.json B.json [...]`` and the same from Python.

>>> from kkv_analysis.studies.run_comparison.study import compare, write_comparison
>>> cmp = compare(["reports/a/paper_reproduction.json", "reports/b/paper_reproduction.json"])  # doctest: +SKIP
>>> cmp.to_pandas()                      # one row per input x run x axis, one column per metric  # doctest: +SKIP
>>> write_comparison(cmp, "reports/compare")   # comparison.pdf and comparison.json  # doctest: +SKIP

Nothing is re-run: each input is read back with :func:`kkv_analysis.studies.load_result` (the JSON and its
``<stem>-signals/`` CSVs), checked to be a paper-reproduction result, and compared by
:func:`~kkv_analysis.studies.run_comparison.result.compare_results`. The comparison's JSON
(:class:`~kkv_analysis.studies.run_comparison.result.RunComparison`, kind ``run_comparison``) records where
each input was read; :func:`load_comparison` reads it back, with the inputs' signals when their files are
still there.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Sequence

from ...errors import ParameterError, ResultFileError
from ...parameters import shown
from ...report.typed import Provenance
from .report import render
from .result import RunComparison, compare_results

__all__ = ["DEFAULT_STEM", "compare", "default_labels", "load_comparison", "render", "write_comparison"]

#: The file stem of the comparison's outputs (``comparison.pdf``, ``comparison.json``) unless named.
DEFAULT_STEM = "comparison"


def default_labels(paths: Sequence[Path]) -> list[str]:
    """Short distinct labels for the inputs: the files' stems, else their folders' names, else A, B, C, ...
    (a stem or folder name longer than 40 characters counts as unusable)."""
    for name in (lambda p: p.stem, lambda p: p.parent.name or p.stem, lambda p: f"{p.parent.name}/{p.stem}"):
        labels = [name(Path(p)) for p in paths]
        if len(set(labels)) == len(labels) and all(0 < len(x) <= 40 and x.isprintable() for x in labels):
            return labels
    return [chr(ord("A") + k) if k < 26 else f"input {k + 1}" for k in range(len(paths))]


def compare(paths: Sequence[str | Path], labels: Sequence[str] | None = None) -> RunComparison:
    """Read saved paper-study results and compare them (the first is the reference).

    Parameters
    ----------
    paths : sequence of path-like
        Two or more ``<study>.json`` files written by ``kkv run studies/paper_reproduction.toml`` (full or
        ``--quick``), each with its ``<study>-signals/`` folder beside it.
    labels : sequence of str, optional
        One name per input for the tables and legends (default :func:`default_labels`).

    Raises
    ------
    ParameterError
        Fewer than two paths, the same file twice, or unusable labels.
    ResultFileError
        An input that cannot be read back, or is not a paper-reproduction result (named with its kind).
    FileNotFoundError
        An input that does not exist.
    """
    from .. import load_result

    if isinstance(paths, (str, Path)) or len(paths) < 2:
        raise ParameterError("compare: paths must name at least two result files; got "
                             + shown(str(paths) if isinstance(paths, (str, Path)) else [str(p) for p in paths]))
    paths = [Path(p) for p in paths]
    resolved = [p.resolve() for p in paths]
    if len(set(resolved)) != len(resolved):
        raise ParameterError(f"compare: the same result file is given twice in {shown([str(p) for p in paths])}")
    results, digest = [], hashlib.sha256()
    for p in paths:
        res = load_result(p)
        if res.kind != "paper_reproduction":
            raise ResultFileError(f"{p}: kkv compare compares paper_reproduction results; this file is a "
                                  f"{res.kind} result")
        results.append(res)
        digest.update(p.read_bytes())
    from ...report import provenance

    prov = provenance(b"")
    prov["config_sha256"] = digest.hexdigest()
    return compare_results(results, list(labels) if labels is not None else default_labels(paths),
                           [str(p) for p in resolved], Provenance.of(prov))


def write_comparison(result: RunComparison, directory: str | Path, stem: str = DEFAULT_STEM) -> list[Path]:
    """Write ``<stem>.pdf`` and ``<stem>.json`` into ``directory`` (created if missing), staged and replaced
    together like a study's files (:class:`~kkv_analysis.report.outputs.OutputSet`); returns their paths.

    Raises
    ------
    OutputError
        The directory cannot be created or written, or an output would replace a compared input.
    """
    from ...limits import check_file_name
    from ...report import write_json
    from ...report.outputs import OutputSet
    from ...report.typed import result_to_json

    if not isinstance(result, RunComparison):
        raise ParameterError(f"write_comparison: result must be a RunComparison (from compare); got "
                             f"{type(result).__name__}")
    check_file_name(f"{stem}.manifest.json", "--name")
    outputs = OutputSet(Path(directory), stem, files=[f"{stem}.pdf", f"{stem}.json"],
                        inputs=[Path(i.path) for i in result.inputs if i.path])
    public = result_to_json(result)
    outputs.prepare()
    try:
        render(result, outputs.path(f"{stem}.pdf"))
        write_json(outputs.path(f"{stem}.json"), public)
        return outputs.commit()
    except BaseException:
        outputs.abandon()
        raise


def load_comparison(path: str | Path) -> RunComparison:
    """The :class:`RunComparison` saved in ``path`` (``kkv compare``'s JSON), with the inputs' sampled signals
    read back from the files it names when they are still there (else without: the report then draws no
    overlay).

    Raises
    ------
    ResultFileError
        Not a comparison this version wrote (the message names the JSON path of the first bad field).
    """
    import dataclasses

    from ...report.typed import read_result_json, result_from_json
    from .. import load_result

    path = Path(path)
    result = result_from_json(RunComparison, read_result_json(path), path.name)
    signals = {}
    for inp in result.inputs:
        p = Path(inp.path)
        if p.is_file():
            try:
                signals[inp.label] = dict(load_result(p).signals)
            except (ResultFileError, FileNotFoundError):
                continue
    return dataclasses.replace(result, signals=signals)
