"""Shared fixtures: short scenarios that run in a fraction of a second."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from kkv_analysis.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def short_scenario() -> Scenario:
    """The default (C1-like) scenario over 0.5 s."""
    s = Scenario(t_final=0.5)
    return dataclasses.replace(s, solver=dataclasses.replace(s.solver, output_dt=0.01))


@pytest.fixture
def repo() -> Path:
    return REPO
