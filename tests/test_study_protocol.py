"""The study protocol (kkv_analysis.studies.protocol): each study declares its hooks; the declarations
agree with its functions (probed here, in the test, with inspect, which the package no longer does); a
module without a declaration is refused by name; importing the package leaves matplotlib's backend alone."""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys
import types

import pytest

from kkv_analysis.errors import ConfigError
from kkv_analysis.studies import STUDY_KINDS
from kkv_analysis.studies.protocol import StudyHooks, StudyModule, hooks_of

OPTIONAL = ("table_names", "write_tables", "write_signals", "read_signals", "store_names", "summary_lines")


@pytest.mark.parametrize("kind", sorted(STUDY_KINDS))
def test_every_study_declares_what_it_offers(kind):
    module = importlib.import_module(STUDY_KINDS[kind])
    hooks = hooks_of(module)
    assert isinstance(module, StudyModule)
    assert hooks.load_takes_directory == ("directory" in inspect.signature(module.load).parameters)
    run_params = inspect.signature(module.run).parameters
    assert hooks.run_takes_output_dir == ("output_dir" in run_params)
    assert hooks.run_takes_scheduler == ("scheduler" in run_params)
    for name in OPTIONAL:
        declared = getattr(hooks, name)
        assert declared is getattr(module, name, None), (kind, name)
    assert getattr(module, "RESULT_TYPE", None) is not None  # every study's result round-trips (issue 13)


def test_a_module_that_does_not_follow_the_protocol_is_named():
    bare = types.ModuleType("my_study")
    bare.load = bare.run = lambda *a, **k: None  # no render, no HOOKS
    with pytest.raises(ConfigError, match="'my_study' does not follow the study protocol"):
        hooks_of(bare)
    bare.render = lambda *a, **k: None
    with pytest.raises(ConfigError, match="declare HOOKS"):
        hooks_of(bare)
    bare.HOOKS = StudyHooks()
    assert hooks_of(bare) == StudyHooks()


def test_a_hook_is_used_only_when_declared(tmp_path):
    """A function that merely carries a hook's name is not called: the runner reads HOOKS only."""
    from kkv_analysis.studies.runner import output_set, study_extras

    m = types.ModuleType("toy_study")
    m.load = m.render = lambda *a, **k: None

    def run(config, *, quick=False, progress=None, output_dir=None, scheduler=None):
        return None

    m.run = run
    m.table_names = lambda stem: [f"{stem}-x.csv"]  # present, but not declared
    m.HOOKS = StudyHooks()
    assert study_extras(m, tmp_path, "tcp://x:1") == {}
    assert output_set(m, None, tmp_path, "s").files == ["s.pdf", "s.json"]
    m.HOOKS = StudyHooks(run_takes_output_dir=True, run_takes_scheduler=True, table_names=m.table_names)
    assert study_extras(m, tmp_path, "tcp://x:1") == {"output_dir": tmp_path, "scheduler": "tcp://x:1"}
    assert output_set(m, None, tmp_path, "s").files == ["s.pdf", "s.json", "s-x.csv"]


def test_importing_the_package_does_not_change_matplotlibs_backend():
    """Notebooks keep their inline backend: no module of the package selects a backend on import (python-control
    itself imports pyplot, which keeps the backend already chosen)."""
    code = (
        "import matplotlib, pkgutil, importlib, sys\n"
        "matplotlib.use('svg')\n"
        "import kkv_analysis\n"
        "for m in pkgutil.walk_packages(kkv_analysis.__path__, 'kkv_analysis.'):\n"
        "    importlib.import_module(m.name)\n"
        "print(matplotlib.get_backend())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["svg"]
