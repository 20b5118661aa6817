"""Error types shared by every stage."""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: names the offending field and says why.

    Parameters
    ----------
    field
        Dotted path of the offending field, e.g. ``"springs.S1.min_length_mm"``.
    reason
        Human-readable reason, e.g. ``"must be smaller than max_length_mm (110)"``.
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        # pickled with its own arguments (the default passes the message alone, which
        # __init__ does not take: raised in a worker process, it broke the pool instead of
        # reaching the caller)
        return type(self), (self.field, self.reason)


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by the user (Ctrl-C) part of the way: how far it got and where its
    finished rows are stored, so that the same call goes on from there.

    Parameters
    ----------
    done
        Tasks finished (resumed ones included).
    total
        Tasks of the sweep.
    store
        The result store holding the finished rows, or None (nothing kept).
    during
        What the tasks were part of (e.g. ``"of a batch of the optimiser"``), said after
        "tasks"; empty for a sweep of its own.
    """

    def __init__(self, done: int, total: int, store: str | None, during: str = "") -> None:
        self.done, self.total, self.store, self.during = done, total, store, during
        kept = (f"their rows are stored in {store}: run the same command again to go on "
                "from there" if store else "nothing was stored")
        what = f"tasks {during}" if during else "tasks"
        super().__init__(f"interrupted with {done} of {total} {what} done; {kept} (no CSV "
                         "was written)")

    def __reduce__(self) -> tuple[type, tuple[int, int, str | None, str]]:
        return type(self), (self.done, self.total, self.store, self.during)
