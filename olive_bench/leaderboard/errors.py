"""The one exception type of the leaderboard package."""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["LeaderboardError"]


class LeaderboardError(ValueError):
    """Result files, a leaderboard entry or a leaderboard file are invalid.

    Attributes:
        problems: Every problem found, one human-readable sentence each (the message joins them).
    """

    def __init__(self, problems: str | Iterable[str], context: str = "") -> None:
        """Collect one problem or many into one error.

        Args:
            problems: A message or an iterable of messages.
            context: Optional heading (e.g. the file checked), put before the list.
        """
        self.problems: list[str] = [problems] if isinstance(problems, str) else list(problems)
        lines = (
            self.problems if len(self.problems) == 1 and not context else [f"  - {p}" for p in self.problems]
        )
        heading = f"{context}: {len(self.problems)} problem(s)\n" if context else ""
        super().__init__(heading + "\n".join(lines))
