"""The budget of a search that has a ``--quick`` variant, defined once for the settings of every such search."""

from __future__ import annotations

__all__ = ["QuickBudget"]


class QuickBudget:
    """Mixin of a settings dataclass with the fields ``population``, ``generations``, ``quick_population`` and
    ``quick_generations`` (a differential-evolution or NSGA-II search): its budget in a full or a ``--quick`` run.
    """

    def budget(self, quick: bool) -> tuple[int, int]:
        """``(population, generations)`` of a full or a ``--quick`` run."""
        return (self.quick_population, self.quick_generations) if quick else (self.population, self.generations)

    def members(self, quick: bool) -> int:
        """The most members the search scores: the initial population and one per member and generation."""
        p, g = self.budget(quick)
        return p * (g + 1)
