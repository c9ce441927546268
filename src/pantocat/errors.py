"""One typed error path for bad input.

Validation collects *every* problem before raising, so a user fixes a file in one go.
Each problem names the field (dotted path) and the allowed range or type.
"""

from __future__ import annotations


class ValidationError(ValueError):
    """Bad user input (scenario, catenary description, FMU parameter).

    Attributes
    ----------
    problems : list[str]
        One human-readable line per problem, each starting with the field name.
    """

    def __init__(self, problems, source: str | None = None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        self.source = source
        head = f"invalid input in {source}" if source else "invalid input"
        super().__init__(head + ":\n  - " + "\n  - ".join(self.problems))


class Problems:
    """Collector for validation problems; ``raise_if_any`` raises one ValidationError."""

    def __init__(self, source: str | None = None):
        self.source = source
        self.items: list[str] = []

    def add(self, field: str, message: str) -> None:
        self.items.append(f"{field}: {message}")

    def __bool__(self) -> bool:
        return bool(self.items)

    def raise_if_any(self) -> None:
        if self.items:
            raise ValidationError(self.items, self.source)


class SolverError(RuntimeError):
    """A numerical failure during a run (non-finite state, no convergence)."""
