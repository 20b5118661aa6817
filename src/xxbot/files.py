"""Result files written atomically, for every stage that writes one.

A file is written to a temporary file beside its target, flushed and fsynced, renamed over the
target and the folder fsynced: a reader never sees a half-written file, and an exception or a
kill on the way leaves the old file (if any) as it was. The new file gets the permissions of an
ordinary new file, ``0o666`` less the umask (:func:`tempfile.mkstemp` makes its file readable
by its owner only).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    """The process's umask (read by setting it and putting it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(path: Path) -> None:
    """Flush a folder's entries (the rename) to disk, where the file system lets a folder be
    opened; elsewhere nothing."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` (``mode`` ``"w"``: text, UTF-8, newlines as
    written; ``"wb"``: bytes); on success fsync it and rename it over ``path``.

    On an exception (or a kill) the target is left untouched and the temporary file removed.
    The folder is made where it is missing.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write: mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        kwargs: dict[str, Any] = {"encoding": "utf-8", "newline": ""} if mode == "w" else {}
        with os.fdopen(fd, mode, **kwargs) as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
        _fsync_dir(target.parent)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_write`; returns the path."""
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return Path(path)


def atomic_savefig(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """``fig.savefig(..., **kwargs)`` (a matplotlib figure) through :func:`atomic_write`, in the
    format of the path's suffix (PNG without one); returns the path."""
    target = Path(path)
    with atomic_write(target, "wb") as fh:
        fig.savefig(fh, format=target.suffix.lstrip(".").lower() or "png", **kwargs)
    return target
