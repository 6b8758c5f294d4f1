"""The budget of the searches with a --quick variant (studies.budget.QuickBudget), shared by the worst-case and
the retune studies' settings."""

from __future__ import annotations

import pytest

from kkv_analysis.studies.retune.config import RetuneBudget
from kkv_analysis.studies.worst_case.config import MarginSearchBudget, ScaleSearch, SearchBudget


@pytest.mark.parametrize("cls", [SearchBudget, MarginSearchBudget, ScaleSearch, RetuneBudget])
def test_full_and_quick_budgets_read_their_own_fields(cls):
    s = cls(population=7, generations=3, quick_population=5, quick_generations=0)
    assert s.budget(False) == (7, 3) and s.budget(True) == (5, 0)
    # a search scores its initial population and one generation's population per generation: 7 (3 + 1) = 28;
    # --quick with no generation after the initial population: 5 (0 + 1) = 5
    assert s.members(False) == 28 and s.members(True) == 5


def test_the_studies_budget_names_are_the_shared_count():
    assert SearchBudget(population=6, generations=2).evaluations(False) == 18  # 6 (2 + 1)
    assert RetuneBudget(population=4, generations=5).designs(False) == 24  # 4 (5 + 1)
