"""Options and helpers shared by the sub-commands."""

from __future__ import annotations

import functools
import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from xxbot.description.io import load_robot
from xxbot.description.robot import Robot
from xxbot.design.evaluate import check_reach
from xxbot.errors import InputError

robot_option = click.option(
    "--robot",
    "robot_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Robot file (TOML); default: the packaged XXbot design.",
)


class Number(click.ParamType):
    """A float or int option value whose parse error is a one-line :class:`InputError` naming
    the option and the value (instead of click's usage block)."""

    def __init__(self, option: str, what: str, kind: type = float) -> None:
        self.option, self.what, self.kind = option, what, kind
        self.name = kind.__name__

    def convert(self, value: object, param: object, ctx: object) -> float | int:
        if isinstance(value, self.kind) and not isinstance(value, bool):
            return value
        try:
            return self.kind(str(value))
        except (TypeError, ValueError):
            article = "an integer" if self.kind is int else "a number"
            raise InputError(self.option, f"{self.what} must be {article}, got {value!r}") \
                from None


def stairs_option(default: tuple[float, float, int] | None, help: str) -> Callable[..., Any]:
    """``--stairs RISE_MM RUN_MM COUNT``, each value parsed by :class:`Number`; validate the
    values with :func:`check_stairs_mm`."""
    return click.option(
        "--stairs",
        nargs=3,
        type=(Number("--stairs", "RISE_MM"), Number("--stairs", "RUN_MM"),
              Number("--stairs", "COUNT", int)),
        default=default,
        show_default=default is not None,
        metavar="RISE_MM RUN_MM COUNT",
        help=help,
    )


def one_blas_thread(command: Callable[..., Any]) -> Callable[..., Any]:
    """Run a command that solves with the BLAS thread pools limited to one thread
    (:func:`xxbot.design.sweep.limit_blas_threads`, threadpoolctl), the previous limits restored
    when it returns: the statics are bit-identical only at a fixed BLAS thread count, so a
    command gives the same numbers on any machine (the matrices are too small for threads to
    pay). Put it below ``@click.command`` and the options, right above the function."""

    @functools.wraps(command)
    def run(*args: Any, **kwargs: Any) -> Any:
        from xxbot.design.sweep import limit_blas_threads

        with limit_blas_threads():
            return command(*args, **kwargs)

    return run


def output_folder(path: Path, option: str = "--out") -> Path:
    """Create the output folder ``path`` (with its parents) and check that a file can be
    written in it, before a command computes anything.

    Raises
    ------
    InputError
        Naming ``option``, where the folder cannot be made or written in (a file in the way,
        no permission, a read-only file system).
    """
    _check_writable(path, option, make=True)
    return path


def output_file(path: Path, option: str) -> Path:
    """Check that the file ``path`` can be written (its folder exists and takes a new file)
    before a command computes anything; the folder is not made.

    Raises
    ------
    InputError
        Naming ``option``: no such folder, not a folder, or one that cannot be written in.
    """
    parent = path.parent
    if not parent.is_dir():
        raise InputError(option, f"no such directory: {parent}" if not parent.exists()
                         else f"not a folder: {parent}")
    _check_writable(parent, option)
    return path


def _check_writable(folder: Path, option: str, make: bool = False) -> None:
    """An :class:`InputError` naming ``option`` where no file can be made in ``folder`` (made
    first, with its parents, when ``make``)."""
    try:
        if make:
            folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise InputError(option, f"cannot write in the folder {folder}: "
                         f"{exc.strerror or exc}") from None


def get_robot(robot_file: Path | None) -> Robot:
    """Load ``--robot`` (or the default design); errors are :class:`InputError`."""
    return load_robot(robot_file)


def check_stairs_mm(stairs: tuple[float, float, int], *, allow_flat: bool = False,
                    max_count: int = 100) -> tuple[float, float, int]:
    """Validate ``--stairs RISE_MM RUN_MM COUNT``; returns (rise [m], run [m], count).

    Raises
    ------
    InputError
        Naming ``--stairs``: a rise or run that is not a finite positive number of mm, or a
        count outside ``1..max_count`` (``0..max_count`` with ``allow_flat``: 0 = flat ground),
        or a staircase that reaches beyond the coordinates a terrain may have (1e6 m). A
        staircase that is merely too steep or too high for the robot is no input error: the
        analyses give their verdict on it.
    """
    rise_mm, run_mm, count = stairs
    for name, v in (("RISE_MM", rise_mm), ("RUN_MM", run_mm)):
        if not (math.isfinite(v) and v > 0):
            raise InputError("--stairs", f"{name} must be a positive number of mm, got {v:g}")
    lowest = 0 if allow_flat else 1
    if not (float(count).is_integer() and lowest <= count <= max_count):
        raise InputError("--stairs", f"COUNT must be a whole number of steps in "
                         f"{lowest}..{max_count}, got {count:g}")
    # a staircase beyond a terrain's reach (flat ground, COUNT 0, reaches less than one step)
    check_reach([(rise_mm, run_mm)], max(int(count), 1), ("--stairs", "--stairs"))
    return rise_mm * 1e-3, run_mm * 1e-3, int(count)
