"""``xxbot`` console script: a click group whose sub-commands live one per module and are
imported only when invoked (so ``xxbot robot`` never imports MuJoCo or matplotlib)."""

from __future__ import annotations

import importlib
import importlib.util
import sys

import click

from xxbot import __version__
from xxbot.errors import InputError, SweepInterrupted

#: command name -> "module:attribute" of its click command.
COMMANDS: dict[str, str] = {
    "robot": "xxbot.cli.robot:robot",
    "show": "xxbot.cli.show:show",
    "climb": "xxbot.cli.climb:climb",
    "simulate": "xxbot.cli.simulate:simulate",
    "export-mjcf": "xxbot.cli.simulate:export_mjcf",
    "envelope": "xxbot.cli.design:envelope",
    "study": "xxbot.cli.design:study",
    "optimize": "xxbot.cli.design:optimize",
}

HELP = {
    "robot": "Print the robot design (or save it as an editable robot file).",
    "show": "Draw the robot in a configuration on a terrain.",
    "climb": "Quasi-static climb (or descent) of a staircase.",
    "simulate": "Dynamic climb on MuJoCo.",
    "export-mjcf": "Write the MuJoCo model (MJCF) of robot and terrain.",
    "envelope": "Climbability envelope over a grid of staircases.",
    "study": "Parameter study and sensitivity ranking.",
    "optimize": "Optimise the design for an objective under constraints.",
}


class LazyGroup(click.Group):
    """A click group that imports a sub-command's module only when it is used."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [n for n in COMMANDS if _available(n)]

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        module, attr = target.split(":")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name == module:
                return None
            raise
        return getattr(mod, attr, None)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(n, HELP.get(n, "")) for n in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


def _available(name: str) -> bool:
    module = COMMANDS[name].split(":")[0]
    return importlib.util.find_spec(module) is not None


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="xxbot")
def cli() -> None:
    """xxbot: design and analysis of tracked stair-climbing robots (XXbot)."""


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the CLI; bad input is a one-line error, exit code 2."""
    try:
        cli.main(args=argv, prog_name="xxbot", standalone_mode=False)
    except InputError as exc:
        click.echo(f"Error: {exc}", err=True)
        return 2
    except click.exceptions.Abort as exc:
        if isinstance(exc.__cause__, SweepInterrupted):  # Ctrl-C in a sweep: how to go on
            text = str(exc.__cause__)
            click.echo(text[:1].upper() + text[1:], err=True)
            return 130
        click.echo("Aborted.", err=True)
        return 1
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
