"""Mutation testing of the core modules with cosmic-ray: the score per module and every surviving mutant.

A mutant is a small semantic change of one module (a sign, a factor, a
comparison, a constant, a dropped branch); it is *killed* when the module's
own fast test selection fails on it. The score of a module is
``killed / (killed + survived)``; every survivor is printed with its line,
operator and diff, to be classed as equivalent (no test could tell it) or
as a gap in the tests. Not part of the default test run: one mutant costs a
pytest start (about 2-4 s here), and a module has hundreds.

Why cosmic-ray (``cosmic-ray`` in the ``test`` extra): it mutates the source
file on disk and runs an arbitrary test command per mutant, so the kernels
(numba ``register_jitable`` functions, run as plain Python under the
selections' ``NUMBA_DISABLE_JIT=1``) are mutated and tested as they are; mutmut 3 rewrites every
function into a trampoline, which numba cannot compile.

Safety: the run happens in a scratch copy of the checkout's tracked files
(``git ls-files``), never in the checkout itself, so an interrupted run
cannot leave a mutated module behind. The compiled engine is not in the
selections (a mutated kernel would recompile it for about 30 s per mutant);
its kernels are the blocks' own, mutated and tested here through the blocks.

Operators left out (``EXCLUDED_OPERATORS``): replacements by bit, shift,
floor-division and modulo operators and by ``is``/``in`` comparisons (on
float arrays they raise at once, so they only cost time), and decorator
removal (removing ``@kernel`` changes nothing in Python by design).

Usage::

    python benchmarks/mutation.py                      # every module below (hours on 2 cores)
    python benchmarks/mutation.py constraint kinematics  # by short name
    python benchmarks/mutation.py --list
    python benchmarks/mutation.py controller --keep     # keep the scratch copy; then, even while it runs:
    python benchmarks/mutation.py --report /tmp/kkv-mutation-XXXX
    python benchmarks/mutation.py disk --sample 20 --seed 1  # a seeded random sample (the same in every session)
    python benchmarks/mutation.py --rerun /tmp/kkv-mutation-XXXX  # its survivors against today's tests
    python benchmarks/mutation.py --stratified 400 --min-per-module 3  # every module, each at least its share

Every module of the package is a target: the hand-picked selections of :data:`TARGETS`, and for every other
module an automatic one (:func:`auto_targets`: the test files that import it). A stratified run shares its
total over the modules in proportion to their mutants (:func:`stratified_shares`, each at least
``--min-per-module``) and ends with a table of the score per module and its Clopper-Pearson 95 % interval
(:func:`summary_table`: the lines to record with the benchmarks' results).

The engine's own modules (``stepper``, ``fused``, ``packing``, ``driver``)
are the exception to the compiled engine being left out: their selections
run the engine's tests with ``NUMBA_DISABLE_JIT=1`` (``Target.env``), so
the engine runs as plain Python and a mutant costs no recompilation.
"""

from __future__ import annotations

import argparse
import ast
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from _common import REPO  # benchmarks/_common.py (the script's own directory)


@dataclass(frozen=True)
class Target:
    """A module to mutate, the tests that must kill its mutants, and optionally the functions to mutate."""

    path: str
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ()  # empty: the whole module
    timeout_s: float = 120.0
    # pytest -k over the whole selection: the compiled engine's tests are left out (see the module docstring)
    keyword: str = "not compiled"
    # extra environment of the test command, e.g. NUMBA_DISABLE_JIT=1 for the engine's own modules
    env: tuple[tuple[str, str], ...] = ()


PAPER = "tests/test_paper_equations.py"
BLOCKS = "tests/test_blocks.py"
# the _into kernels of the compiled engine against the array kernels (plain Python, no compilation)
INTO = "tests/test_into_kernels.py"

MARGINS = ("tests/test_margins.py", "tests/test_margins_references.py")
# the engine's own modules: numba's JIT off, so that a mutant costs no recompilation (about 30 s); the
# engine then runs as plain Python (about 15 s for the selection) and is compared with the interconnect
NO_JIT = (("NUMBA_DISABLE_JIT", "1"),)
ENGINE_TESTS = ("tests/test_engine.py", "tests/test_band_exit.py")
ENGINE_KEYWORD = "not paper_study and not warm_up and not cache and not primitives"

MONTE_CARLO = ("tests/test_monte_carlo.py", "tests/test_monte_carlo_store.py")
MONTE_CARLO_KEYWORD = "not compiled and not quick_study_through_the_cli and not worker_that_dies"

TARGETS: dict[str, Target] = {
    # every block's equations are written once (its ``_into`` kernel); the python-control blocks run them
    # compiled, so the block selections run with numba's JIT off (NO_JIT: the kernels as plain Python, a
    # mutant costs no recompilation); they hold the blocks to the paper's equations and the ``_into`` calls
    # at offsets to the array forms
    "kinematics": Target("kkv_analysis/blocks/kinematics.py", (PAPER, BLOCKS, INTO), env=NO_JIT),
    "constraint": Target("kkv_analysis/blocks/constraint.py", (PAPER, BLOCKS, "tests/test_band_exit.py", INTO), env=NO_JIT),
    # the law and the plant: the independent reference alone (each mutant then costs ~3-5 s)
    "controller": Target("kkv_analysis/blocks/controller.py", (PAPER, INTO), env=NO_JIT),
    "plant": Target("kkv_analysis/blocks/plant.py", (PAPER, INTO), env=NO_JIT),
    "observer": Target("kkv_analysis/blocks/observer.py", (PAPER, INTO), env=NO_JIT),
    "actuator": Target("kkv_analysis/blocks/actuator.py", (PAPER, BLOCKS, INTO), env=NO_JIT),
    "rbf": Target("kkv_analysis/blocks/rbf.py", (PAPER, INTO), env=NO_JIT),
    # the reference also outputs a user's command series (series_reference_output): the external-input tests
    "reference": Target("kkv_analysis/blocks/reference.py", (BLOCKS, "tests/test_baselines.py", INTO,
                                                             "tests/test_user_blocks.py"), env=NO_JIT),
    # the DOBC baseline: its own line-by-line reference (tests/test_dobc_equations.py) and the baseline tests
    "ndo": Target("kkv_analysis/blocks/ndo.py", ("tests/test_dobc_equations.py", "tests/test_baselines.py", INTO), env=NO_JIT),
    "dobc": Target("kkv_analysis/blocks/dobc.py", ("tests/test_dobc_equations.py", "tests/test_baselines.py",
                                                   INTO), env=NO_JIT),
    "lmi": Target("kkv_analysis/audit/lmi.py", ("tests/test_audit_lmi.py",)),
    "stepper": Target("kkv_analysis/engine/stepper.py", ENGINE_TESTS, keyword=ENGINE_KEYWORD, env=NO_JIT),
    "fused": Target("kkv_analysis/engine/fused.py", ENGINE_TESTS, keyword=ENGINE_KEYWORD, env=NO_JIT),
    "packing": Target("kkv_analysis/engine/packing.py", ENGINE_TESTS, keyword=ENGINE_KEYWORD, env=NO_JIT),
    "driver": Target("kkv_analysis/engine/driver.py", ENGINE_TESTS, keyword=ENGINE_KEYWORD, env=NO_JIT),
    "paper_verdicts": Target(
        "kkv_analysis/studies/paper_reproduction/result.py", ("tests/test_thresholds.py",), functions=("verdicts",)
    ),
    "method_verdicts": Target(
        # the comparison's verdict matrices and claim verdicts (issue 13 moved them out of method_comparison.py)
        "kkv_analysis/studies/method_comparison/verdicts.py", ("tests/test_comparison_report.py",
                                                        "tests/test_method_comparison.py"),
        keyword="not quick_study",
    ),
    "margins_criteria": Target(
        "kkv_analysis/linear/criteria.py", ("tests/test_margins_findings.py", "tests/test_margins_study.py"),
        functions=("criteria_of",), keyword="criteria or finding or threshold",
    ),
    "margins_envelope": Target(
        "kkv_analysis/studies/margins/study.py", ("tests/test_margins_study.py",),
        functions=("envelope_intervals",), keyword="envelope_logic",
    ),
    "trim": Target(
        "kkv_analysis/linear/trim.py", ("tests/test_thresholds.py", "tests/test_trim_loops.py"),
        functions=("trim_plant", "trim_closed_loop", "_refine"),
    ),
    "parameters": Target("kkv_analysis/parameters.py", ("tests/test_parameters.py",)),
    # linear/margins.py is the facade and the result types; the formulas are in classical, disk and lti
    "margins": Target("kkv_analysis/linear/margins.py", MARGINS),
    "classical": Target("kkv_analysis/linear/classical.py", MARGINS),
    "disk": Target("kkv_analysis/linear/disk.py", MARGINS),
    "lti": Target("kkv_analysis/linear/lti.py", MARGINS),
    "mu": Target("kkv_analysis/linear/mu.py", MARGINS),
    # without the CLI quick study (about 170 s: it compiles the engine in a process cluster) and the worker-death
    # test (10 s); the rest of both files takes about 45 s
    "sampling": Target("kkv_analysis/montecarlo/sampling.py", MONTE_CARLO, keyword=MONTE_CARLO_KEYWORD),
    "store": Target("kkv_analysis/montecarlo/store.py", MONTE_CARLO, keyword=MONTE_CARLO_KEYWORD),
    # stop conditions and the band-exit location (issue 14 moved them out of simulation.py), and the run results
    "stops": Target(
        "kkv_analysis/stops.py",
        ("tests/test_stops.py", "tests/test_band_exit_location.py", "tests/test_band_exit.py", "tests/test_simulation.py",
         "tests/test_degenerate_runs.py"),
        timeout_s=300.0,
    ),
    "runs": Target("kkv_analysis/runs.py", ("tests/test_simulation.py", "tests/test_python_control_types.py",
                                            "tests/test_engine.py"), keyword="not compiled"),
    # the records hold the gain-matching rule and the error-dynamics gains the comparison study checks
    "methods": Target("kkv_analysis/methods/dobc/__init__.py", ("tests/test_methods.py", "tests/test_baselines.py",
                                                               "tests/test_trim_loops.py",
                                                               "tests/test_method_comparison.py"),
                      keyword="not quick_study"),
    "methods_proposed": Target("kkv_analysis/methods/proposed/__init__.py",
                               ("tests/test_methods.py", "tests/test_baselines.py", "tests/test_trim_loops.py"),
                               keyword="not quick_study"),
    "method_record": Target("kkv_analysis/methods/record.py", ("tests/test_methods.py", "tests/test_baselines.py")),
    "layout": Target("kkv_analysis/blocks/layout.py", ("tests/test_layouts.py",)),
    "simulation": Target(
        "kkv_analysis/simulation.py", ("tests/test_simulation.py", "tests/test_band_exit.py", "tests/test_degenerate_runs.py"),
        timeout_s=300.0,
    ),
    # the reductions to the numbers a reader sees (issue 34): the guard tests beside each module's own
    "mc_analysis": Target("kkv_analysis/montecarlo/analysis.py",
                          ("tests/test_guard_mc_analysis.py", "tests/test_monte_carlo_margins.py")),
    "mc_result": Target("kkv_analysis/studies/monte_carlo/result.py",
                        ("tests/test_guard_mc_result.py", "tests/test_monte_carlo_report.py")),
    "overview": Target("kkv_analysis/studies/overview/study.py", ("tests/test_guard_overview.py", "tests/test_overview.py"),
                       functions=("combine", "verdict_words")),
    "overview_answer": Target("kkv_analysis/studies/overview/report.py",
                              ("tests/test_guard_overview.py", "tests/test_overview.py"),
                              functions=("answer", "_central", "_rests", "_few", "_where")),
    "evidence": Target("kkv_analysis/evidence.py", ("tests/test_guard_overview.py", "tests/test_evidence.py")),
    "worst_margins": Target("kkv_analysis/linear/operating_point.py",
                            ("tests/test_guard_margins.py", "tests/test_operating_point.py"),
                            functions=("worst_margins", "_classical_worst")),
    "criteria": Target("kkv_analysis/linear/criteria.py", ("tests/test_guard_margins.py",
                                                          "tests/test_margins_findings.py")),
    "margins_result": Target("kkv_analysis/studies/margins/result.py",
                             ("tests/test_guard_margins.py", "tests/test_margins_findings.py"),
                             keyword="not render and not round_trip"),
    "rate_certificate": Target("kkv_analysis/audit/certificates.py", ("tests/test_guard_audit.py",
                                                                      "tests/test_audit_grades.py"),
                               functions=("rate_records",)),
    "item_grade": Target("kkv_analysis/audit/exact.py", ("tests/test_guard_audit.py", "tests/test_audit_report.py"),
                         functions=("item_grade", "exact_row")),
    "paper_numbers": Target("kkv_analysis/studies/paper_reproduction/result.py",
                            ("tests/test_guard_study_numbers.py", "tests/test_report_bottom_lines.py"),
                            functions=("_deciding_number",)),
    "comparison_numbers": Target("kkv_analysis/studies/method_comparison/result.py",
                                 ("tests/test_guard_study_numbers.py", "tests/test_comparison_report.py"),
                                 functions=("comparator_range_text", "band_words", "findings", "_summary"),
                                 keyword="not pdf and not json_round_trip and not read_signals"),
    "lti_memo": Target("kkv_analysis/linear/lti.py", ("tests/test_guard_memo.py", *MARGINS),
                       functions=("_sys_key", "_remember", "_freqresp", "_laub")),
    "retune_choice": Target("kkv_analysis/studies/retune/study.py", ("tests/test_guard_retune.py", "tests/test_retune.py"),
                            functions=("best_compromise", "pareto_front", "_shortfall", "bindings")),
    "search_costs": Target("kkv_analysis/montecarlo/search.py", ("tests/test_guard_search.py", "tests/test_worst_case.py"),
                           functions=("_band_cost", "_tracking_value", "_tracking_cost", "_disk_value", "_disk_cost",
                                      "worse", "badness", "evaluate", "convergence", "is_failure")),
    "worst_sample": Target("kkv_analysis/studies/worst_case/study.py", ("tests/test_guard_search.py",),
                           functions=("_worst_sample",)),
    "mu_grid": Target("kkv_analysis/linear/mu.py", ("tests/test_guard_pruning.py", "tests/test_margins.py"),
                      functions=("_grid_bounds_many", "mu_lower")),
}

#: Most test files an automatic target (:func:`auto_targets`) runs: those named after the module first.
AUTO_MAX_TESTS = 4

def _imported_modules(file: Path, package: str = "") -> set[str]:
    """The ``kkv_analysis`` modules a file imports (``from a.b import c`` counts ``a.b`` and ``a.b.c``);
    ``package``: the dotted package of a module of the package itself, to resolve its relative imports."""
    out: set[str] = set()
    try:
        tree = ast.parse(file.read_text())
    except SyntaxError:
        return out
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                if not package:
                    continue
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            out.add(module)
            out.update(f"{module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.startswith("kkv_analysis")}


def auto_targets(repo: Path = REPO) -> dict[str, Target]:
    """A target for every module of the package that :data:`TARGETS` does not name: its tests are the
    (default-run) test files that import it, those named after it first, at most :data:`AUTO_MAX_TESTS`.

    The short name is ``package.module`` (``linear.robust``, ``studies.claims``); a module that no test
    file imports takes the test files of the nearest modules that import it; one reached by neither gets no
    target and is listed by ``--list``. The explicit targets keep their
    hand-picked selections (the compiled engine's modules need ``NUMBA_DISABLE_JIT``, the blocks the
    independent reference); the automatic ones give every other module at least its share of a
    stratified sample (``--stratified``).
    """
    named = {t.path for t in TARGETS.values()}
    tests = sorted((repo / "tests").glob("test_*.py"))
    imports = {t: _imported_modules(t) for t in tests}
    modules = {}  # dotted name -> path, for every module of the package
    for path in sorted((repo / "kkv_analysis").rglob("*.py")):
        if "__pycache__" not in path.parts:
            # a package's __init__ under the package's own name (what ``from kkv_analysis.report import`` names)
            modules[path.relative_to(repo).with_suffix("").as_posix().replace("/", ".").removesuffix(".__init__")] = path
    importers = {d: _imported_modules(p, d.rsplit(".", 1)[0] if p.name != "__init__.py" else d)
                 for d, p in modules.items()}
    out: dict[str, Target] = {}
    for dotted, path in modules.items():
        rel = path.relative_to(repo).as_posix()
        if rel in named or path.name == "__init__.py":
            continue
        users = [t for t in tests if dotted in imports[t]]
        seen = {dotted}
        level = {dotted}
        while not users and level:
            # imported by no test file: the test files of the nearest modules that import it (a result
            # module through its study, a figure module through its report and its study)
            level = {d for d, imp in importers.items() if imp & level and d not in seen}
            seen |= level
            users = sorted({t for t in tests if imports[t] & level})
        if not users:
            continue
        stem = path.stem
        users.sort(key=lambda t: (stem not in t.name, t.stat().st_size, t.name))
        parts = dotted.split(".")[1:]
        short = ".".join(parts[-2:]) if len(parts) > 1 else parts[0]
        out[short] = Target(rel, tuple(t.relative_to(repo).as_posix() for t in users[:AUTO_MAX_TESTS]))
    return out


def all_targets() -> dict[str, Target]:
    """:data:`TARGETS` and :func:`auto_targets`: every module of the package some test file imports."""
    return {**TARGETS, **auto_targets()}


def stratified_shares(eligible: dict[str, int], total: int, minimum: int) -> dict[str, int]:
    """Per-module sample sizes: ``total`` mutants shared in proportion to each module's eligible mutants
    (largest remainders), each module at least ``minimum`` (or all it has), never more than it has.

    Stratified so that every module is sampled at least its share: a score per module with its interval,
    rather than one score dominated by the largest modules.
    """
    if total < 0 or minimum < 0:
        raise ValueError(f"stratified_shares: total and minimum must be >= 0; got {total}, {minimum}")
    pool = sum(eligible.values())
    shares = {}
    rema = []
    for name, n in eligible.items():
        exact = total * n / pool if pool else 0.0
        shares[name] = min(n, max(minimum, int(exact)))
        rema.append((exact - int(exact), name))
    left = total - sum(shares.values())
    for _, name in sorted(rema, reverse=True):
        if left <= 0:
            break
        if shares[name] < eligible[name]:
            shares[name] += 1
            left -= 1
    return shares


EXCLUDED_OPERATORS = (
    r"core/ReplaceBinaryOperator_\w+_(RShift|LShift|BitOr|BitAnd|BitXor|FloorDiv|Mod)$",
    r"core/ReplaceBinaryOperator_(RShift|LShift|BitOr|BitAnd|BitXor|FloorDiv|Mod)_\w+$",
    r"core/ReplaceComparisonOperator_\w+_(Is|IsNot|In|NotIn)$",
    r"core/RemoveDecorator$",
)


def _scratch_copy() -> Path:
    """The checkout's tracked files (and this working tree's edits) copied to a temporary directory."""
    files = subprocess.run(["git", "ls-files"], cwd=REPO, check=True, capture_output=True, text=True).stdout.split()
    dest = Path(tempfile.mkdtemp(prefix="kkv-mutation-"))
    for f in files:
        src = REPO / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)
    return dest


def _test_command(target: Target) -> str:
    sel = " ".join(target.tests)
    k = f" -k '{target.keyword}'" if target.keyword else ""
    # through env(1): cosmic-ray splits the command with shlex and runs it without a shell
    env = ("env " + "".join(f"{name}={value} " for name, value in target.env)) if target.env else ""
    return f"{env}{sys.executable} -m pytest -x -q -n 0 -p no:cacheprovider{k} {sel}"


def _function_lines(path: Path, names: tuple[str, ...]) -> list[tuple[int, int]]:
    tree = ast.parse(path.read_text())
    spans = [(n.lineno, n.end_lineno) for n in ast.walk(tree)
             if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.name in names]
    missing = set(names) - {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    if missing:
        raise SystemExit(f"mutation: {path}: no function(s) {sorted(missing)}")
    return spans


def _docstring_lines(path: Path) -> set[int]:
    """Lines of docstrings (cosmic-ray does not mutate strings, but keep numbers in them out regardless)."""
    out: set[int] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                out.update(range(first.lineno, first.end_lineno + 1))
    return out


def _parameter_default_lines(path: Path) -> set[int]:
    """Lines of ``name: type = param(default, ...)`` fields (the Validated dataclasses' declared defaults)."""
    out: set[int] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ClassDef):
            for stmt in node.body:
                if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.value, ast.Call)
                        and getattr(stmt.value.func, "id", None) == "param"):
                    out.update(range(stmt.lineno, stmt.end_lineno + 1))
    return out


def _skip(db_path: Path, module: Path, target: Target, sample: int | None = None, seed: int = 0) -> int:
    """Mark excluded operators, docstrings, parameter defaults and lines outside ``target.functions`` as
    skipped, and with ``sample`` all but a seeded random sample of that many of the rest; returns how many.

    Parameter defaults (``param(0.9, ...)`` fields) are left out: they are the paper's Sec. 4 values
    (or ours), each declared once with its source in the field's doc and printed in every report's
    configuration table; a test that repeats them would be a typed-in copy, and the equation tests
    draw every parameter at random instead.
    """
    import random

    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    excluded = re.compile("|".join(f"(?:{e})" for e in EXCLUDED_OPERATORS))
    spans = _function_lines(module, target.functions) if target.functions else None
    doc = _docstring_lines(module)
    defaults = _parameter_default_lines(module)
    n = 0
    with use_db(str(db_path), WorkDB.Mode.open) as db:
        keep = {}  # job id -> the mutation's place (module, operator, occurrence, position)
        for item in list(db.pending_work_items):
            why = None
            for m in item.mutations:
                line = m.start_pos[0]
                if excluded.match(m.operator_name):
                    why = "excluded operator"
                elif spans is not None and not any(a <= line <= b for a, b in spans):
                    why = "outside the selected functions"
                elif line in doc:
                    why = "in a docstring"
                elif line in defaults:
                    why = "a parameter default"
            if why:
                db.set_result(item.job_id, WorkResult(output=why, worker_outcome=WorkerOutcome.SKIPPED))
                n += 1
            else:
                keep[item.job_id] = tuple((str(m.module_path), m.operator_name, m.occurrence, tuple(m.start_pos))
                                          for m in item.mutations)
        if sample is not None and sample < len(keep):
            # drawn from the mutations in a fixed order (not from cosmic-ray's job ids, which are random uuids),
            # so that one seed gives the same sample in every session of an unchanged module
            by_place = sorted(keep, key=keep.__getitem__)
            chosen = set(random.Random(seed).sample(by_place, sample))
            for job in keep:
                if job not in chosen:
                    db.set_result(job, WorkResult(output="not in the sample", worker_outcome=WorkerOutcome.SKIPPED))
                    n += 1
    return n


def read_session(name: str, target: Target, db: Path, skipped: int | None = None) -> dict:
    """Counts and survivors of a (possibly unfinished) cosmic-ray session ``db``."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    killed, survivors, incompetent, timeouts, n_skipped, n_unsampled = 0, [], 0, 0, 0, 0
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        total = wdb.num_work_items
        for item, result in wdb.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                n_skipped += 1
                n_unsampled += result.output == "not in the sample"
                continue
            if result.test_outcome == TestOutcome.SURVIVED:
                m = item.mutations[0]
                survivors.append({"line": m.start_pos[0], "operator": m.operator_name, "occurrence": m.occurrence,
                                  "diff": result.diff})
            elif result.test_outcome == TestOutcome.INCOMPETENT:
                incompetent += 1
            elif result.worker_outcome in (WorkerOutcome.ABNORMAL, WorkerOutcome.EXCEPTION):
                timeouts += 1
            else:
                killed += 1
        pending = sum(1 for _ in wdb.pending_work_items)
    return {"name": name, "path": target.path, "total": total, "skipped": n_skipped if skipped is None else skipped,
            "killed": killed, "incompetent": incompetent, "timeouts": timeouts, "pending": pending,
            "unsampled": n_unsampled,
            "survivors": sorted(survivors, key=lambda s: s["line"]), "baseline_s": float("nan"), "exec_s": float("nan")}


def run_target(name: str, target: Target, scratch: Path, sample: int | None = None, count_only: bool = False,
               seed: int = 0) -> dict:
    """Init, filter and execute one cosmic-ray session in ``scratch``; returns the counts and survivors."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    cfg = scratch / f"mutation-{name}.toml"
    db = scratch / f"mutation-{name}.sqlite"
    cfg.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{target.path}"\n'
        f"timeout = {target.timeout_s}\n"
        "excluded-modules = []\n"
        f"test-command = {_toml_str(_test_command(target))}\n"
        "[cosmic-ray.distributor]\n"
        'name = "local"\n'
    )
    env = {**_env(), "PYTHONPATH": str(scratch)}
    db.unlink(missing_ok=True)  # a fresh session (a count before a stratified run inits the same file)
    subprocess.run(["cosmic-ray", "init", str(cfg), str(db)], cwd=scratch, env=env, check=True)
    skipped = _skip(db, scratch / target.path, target, sample, seed)
    if count_only:
        out = read_session(name, target, db, skipped)
        print(f"{name}: {out['pending']} mutants to run ({skipped} skipped of {out['total']})")
        return out
    t0 = time.perf_counter()
    base = subprocess.run(_test_command(target), shell=True, cwd=scratch, env=env, capture_output=True, text=True)
    t_base = time.perf_counter() - t0
    if base.returncode != 0:
        raise SystemExit(f"mutation: {name}: the test selection fails unmutated:\n{base.stdout[-3000:]}")
    t1 = time.perf_counter()
    subprocess.run(["cosmic-ray", "exec", str(cfg), str(db)], cwd=scratch, env=env, check=True)
    t_exec = time.perf_counter() - t1
    out = read_session(name, target, db, skipped)
    out.update(baseline_s=t_base, exec_s=t_exec)
    return out


def _toml_str(s: str) -> str:
    return "'''" + s + "'''"


def _env() -> dict:
    """The test commands' environment: this one, without the test session's engine warm-up (conftest.py).

    The selections leave the compiled engine out; the warm-up would compile it (all four specialisations,
    minutes on a loaded machine) for every mutant of a kernel the engine is built from.
    """
    import os

    return {**os.environ, "KKV_ENGINE_WARM_UP": "0"}


def score_interval(detected: int, tested: int) -> tuple[float, float, float]:
    """The score ``detected / tested`` and its Clopper-Pearson 95 % interval (NaNs when nothing was tested)."""
    from scipy.stats import beta

    if not tested:
        return float("nan"), float("nan"), float("nan")
    lo = float(beta.ppf(0.025, detected, tested - detected + 1)) if detected else 0.0
    hi = float(beta.ppf(0.975, detected + 1, tested - detected)) if detected < tested else 1.0
    return detected / tested, lo, hi


def summary_table(results: list[dict]) -> str:
    """One line per module: score, 95 % interval, mutants tested of those eligible, survivors (markdown)."""
    lines = ["| module | path | score | 95 % interval | tested / eligible | survivors |", "|---|---|---|---|---|---|"]
    for r in results:
        detected = r["killed"] + r["incompetent"] + r["timeouts"]
        tested = detected + len(r["survivors"])
        sc, lo, hi = score_interval(detected, tested)
        eligible = tested + r.get("unsampled", 0) + r.get("pending", 0)
        lines.append(f"| {r['name']} | {r['path']} | {100 * sc:.0f} % | [{100 * lo:.0f}, {100 * hi:.0f}] % | "
                     f"{tested} / {eligible} | {len(r['survivors'])} |")
    return "\n".join(lines)


def report(r: dict) -> None:
    # killed: tests failed; incompetent: the mutant broke the module (import error, raise); timeouts: killed by
    # the timeout or an abnormal exit. All three are detected mutants.
    detected = r["killed"] + r["incompetent"] + r["timeouts"]
    tested = detected + len(r["survivors"])
    score = detected / tested if tested else float("nan")
    print(f"\n== {r['name']} ({r['path']}): score {100 * score:.1f} % = {detected} / {tested} detected "
          f"(killed {r['killed']}, incompetent {r['incompetent']}, timeout/abnormal {r['timeouts']}); "
          f"{r['skipped']} skipped of {r['total']}" + (f", {r['pending']} NOT RUN YET" if r.get("pending") else "")
          + f"; baseline {r['baseline_s']:.1f} s, run {r['exec_s']:.0f} s")
    if r.get("unsampled") and tested:
        # Clopper-Pearson 95 % interval of the module's score from the sample
        _, lo, hi = score_interval(detected, tested)
        print(f"   a random sample of {tested} of {tested + r['unsampled'] + r.get('pending', 0)} mutants: "
              f"95 % interval of the module's score [{100 * lo:.1f}, {100 * hi:.1f}] %")
    for s in r["survivors"]:
        diff = "\n".join(line for line in (s["diff"] or "").splitlines() if line.startswith(("+", "-"))
                         and not line.startswith(("+++", "---")))
        print(f"  survived: line {s['line']} {s['operator']} #{s['occurrence']}\n    " + diff.replace("\n", "\n    "))


def _changed_lines(diff: str | None) -> list[str]:
    return [line for line in (diff or "").splitlines() if line.startswith(("+", "-")) and not line.startswith(("+++", "---"))]


def rerun_survivors(old: Path) -> None:
    """Apply each survivor of the sessions kept in ``old`` to a fresh copy of this checkout and run its tests.

    The mutation is re-made by ``cosmic-ray apply`` from its operator and occurrence, and its diff is
    compared with the one recorded (a module edited since would shift the occurrences: such a
    survivor is reported as ``moved`` and not run). Prints ``killed`` or ``SURVIVED`` per mutant.
    """
    import difflib
    import os

    scratch = _scratch_copy()
    try:
        for db in sorted(old.glob("mutation-*.sqlite")):
            name = db.stem.removeprefix("mutation-")
            target = all_targets()[name]
            survivors = read_session(name, target, db)["survivors"]
            module = scratch / target.path
            original = module.read_text()
            env = {**_env(), "PYTHONPATH": str(scratch)}
            killed = 0
            print(f"\n== {name}: re-running {len(survivors)} survivor(s) of {db}")
            for s in survivors:
                subprocess.run(["cosmic-ray", "apply", target.path, s["operator"], str(s["occurrence"])],
                               cwd=scratch, env=env, check=True, capture_output=True)
                diff = "\n".join(difflib.unified_diff(original.splitlines(), module.read_text().splitlines(),
                                                      lineterm=""))
                if _changed_lines(diff) != _changed_lines(s["diff"]):
                    outcome = "moved (the module changed since; not run)"
                else:
                    try:
                        run = subprocess.run(_test_command(target), shell=True, cwd=scratch, env=env,
                                             capture_output=True, text=True, timeout=target.timeout_s)
                        dead = run.returncode != 0
                    except subprocess.TimeoutExpired:
                        dead = True
                    killed += dead
                    outcome = "killed" if dead else "SURVIVED"
                module.write_text(original)
                os.utime(module)
                print(f"  {outcome}: line {s['line']} {s['operator']} #{s['occurrence']}\n    "
                      + "\n    ".join(_changed_lines(s["diff"])))
            print(f"   {killed} of {len(survivors)} now killed")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", help=f"short names (default: all): {', '.join(TARGETS)}")
    ap.add_argument("--list", action="store_true", help="list the targets and their test selections")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copy (its sqlite sessions) for cr-report")
    ap.add_argument("--sample", type=int, metavar="N",
                    help="run a seeded random sample of N mutants per module (the score is then an estimate)")
    ap.add_argument("--seed", type=int, default=0, help="seed of --sample (default 0)")
    ap.add_argument("--stratified", type=int, metavar="TOTAL",
                    help="share TOTAL mutants over the modules in proportion to their mutants (each at least "
                         "--min-per-module): a score per module with its interval")
    ap.add_argument("--min-per-module", type=int, default=5, metavar="N",
                    help="least sample of a module in a --stratified run (default 5)")
    ap.add_argument("--rerun", metavar="SCRATCH", type=Path,
                    help="re-run the survivors of a kept scratch copy's sessions against this checkout's tests")
    ap.add_argument("--count", action="store_true", help="only count the mutants each module would run")
    ap.add_argument("--report", metavar="SCRATCH", type=Path,
                    help="only report the sessions of a kept scratch copy (also an unfinished or interrupted run)")
    args = ap.parse_args(argv)
    targets = all_targets()
    if args.report:
        results = []
        for db in sorted(args.report.glob("mutation-*.sqlite")):
            name = db.stem.removeprefix("mutation-")
            results.append(read_session(name, targets[name], db))
            report(results[-1])
        print("\n" + summary_table(results))
        return
    if args.rerun:
        rerun_survivors(args.rerun)
        return
    if args.list:
        for k, t in targets.items():
            print(f"{k:<15} {t.path}{' :: ' + ', '.join(t.functions) if t.functions else ''}\n{'':<15} {_test_command(t)}")
        covered = {t.path for t in targets.values()}
        untested = sorted(p.relative_to(REPO).as_posix() for p in (REPO / "kkv_analysis").rglob("*.py")
                          if p.name != "__init__.py" and p.relative_to(REPO).as_posix() not in covered)
        print(f"\nno test file imports (no target): {', '.join(untested) or 'none'}")
        return
    names = args.modules or list(targets)
    unknown = [n for n in names if n not in targets]
    if unknown:
        raise SystemExit(f"mutation: unknown module(s) {unknown}; known: {', '.join(targets)}")
    if args.stratified is not None and args.sample is not None:
        raise SystemExit("mutation: give --sample (per module) or --stratified (a total), not both")
    scratch = _scratch_copy()
    print(f"scratch copy: {scratch}")
    results = []
    try:
        samples = dict.fromkeys(names, args.sample)
        if args.stratified is not None:
            eligible = {n: run_target(n, targets[n], scratch, count_only=True)["pending"] for n in names}
            samples = stratified_shares(eligible, args.stratified, args.min_per_module)
            print("stratified sample: " + ", ".join(f"{n} {samples[n]} of {eligible[n]}" for n in names))
        for n in names:
            r = run_target(n, targets[n], scratch, samples[n], args.count, args.seed)
            if not args.count:
                report(r)
                results.append(r)
            sys.stdout.flush()
        if results:
            print("\n" + summary_table(results))
    finally:
        if not args.keep:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
