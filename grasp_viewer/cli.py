"""The `grasp-viewer` command line: a Typer app whose commands live in grasp_viewer.commands.*.

Each command module exposes `register(app)`. Bad input anywhere surfaces as tracker.errors.InputError
and becomes one line on stderr and exit code 2, and so does a flag the command line parser refuses (a
word where a number goes, an unknown option): Typer would draw a box of several lines around it. Ctrl-C,
SIGTERM and SIGHUP stop a command at a safe point (support.interrupts) with exit code 130, 143 or 129,
never a traceback. Nothing else is caught here, so bugs keep their tracebacks.
"""

from __future__ import annotations

import importlib
import os
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

import typer

from grasp_viewer.support.interrupts import INTERRUPTED, stop_code, stop_name, stop_signals_handled
from tracker.errors import InputError

try:  # Typer 0.2x carries its own copy of Click, whose exceptions the parser raises
    from typer._click import exceptions as parser_errors
except ImportError:  # older Typer parses with Click itself
    from click import exceptions as parser_errors

COMMANDS = ("run", "replay", "diff", "eval", "models", "view", "report", "scenarios", "ablate", "tune")
"""The commands, each defined by grasp_viewer.commands.<name>."""

HELP = (
    "GRASPTrack tracker and visual debugger: run sequences, record every intermediate to Rerun, "
    "replay recordings and explain identity switches."
)


def build_app(commands: Sequence[str] = COMMANDS) -> typer.Typer:
    """The Typer app with these commands (their modules imported now)."""
    app = typer.Typer(
        name="grasp-viewer",
        help=HELP,
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode="rich",
    )

    # With one command registered, Typer would make it the program itself; a callback keeps the group.
    @app.callback()
    def _group() -> None:
        pass

    for name in commands:
        importlib.import_module(f"grasp_viewer.commands.{name}").register(app)
    return app


def commands_for(args: Sequence[str]) -> Sequence[str]:
    """The command the arguments invoke, alone, when the first one names it: a command imports only what
    it runs on (the viewer's modules bring rerun and pandas, about 0.5 s, which `run` does not need).
    Anything else (the top-level help, an unknown command) gets every command, to list them."""
    return (args[0],) if args and args[0] in COMMANDS else COMMANDS


def _one_line_warning(message: Warning | str, *args: object, **kwargs: object) -> None:
    """Warnings about the input (e.g. NaN depth masked out) as one line, like errors."""
    print(f"grasp-viewer: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point; `argv` (without the program name) is for tests, default sys.argv[1:]."""
    # Rerun's SDK phones home unless told not to; a debugging tool for offline labs must not.
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    # Rerun's own log lines (a truncated recording's "Ignoring the incomplete last message...", a full
    # disk's "Failed to write log stream") would come before ours, which say what happened in one line
    # (RUST_LOG=warn shows them).
    os.environ.setdefault("RUST_LOG", "off")
    with warnings.catch_warnings():
        warnings.simplefilter("default", UserWarning)
        warnings.showwarning = _one_line_warning
        try:
            # standalone_mode=False: the parser's errors come here instead of into Typer's box; an exit
            # code (typer.Exit, Ctrl-C's 130) comes back as the return value.
            args = list(argv) if argv is not None else sys.argv[1:]
            with stop_signals_handled():
                try:
                    command = typer.main.get_command(build_app(commands_for(args)))
                    code = command.main(args=args, prog_name="grasp-viewer", standalone_mode=False)
                except KeyboardInterrupt:  # while the command's modules import
                    stopped()
                if code == INTERRUPTED:
                    code = stop_code()  # a command that kept what it had: which signal stopped it
        except InputError as error:
            fail(str(error))
        except parser_errors.NoArgsIsHelpError as error:
            error.show()  # the help, as for --help (Typer's rich help is printed as the error is made)
            sys.exit(error.exit_code)
        except parser_errors.UsageError as error:
            where = f" (see `{error.ctx.command_path} --help`)" if error.ctx is not None else ""
            fail(f"{error.format_message()}{where}", error.exit_code)
        except parser_errors.ClickException as error:
            fail(error.format_message(), error.exit_code)
        except typer.Abort:
            stopped()  # the parser's word for a KeyboardInterrupt the command did not keep anything of
    sys.exit(code if isinstance(code, int) else 0)


def stopped() -> NoReturn:
    """A stop that no command turned into kept outputs (its modules importing, a sweep's runs; every output
    is written whole or not at all): one line, and the stop's exit code."""
    print(f"grasp-viewer: stopped by {stop_name()}; no output written", file=sys.stderr)
    sys.exit(stop_code())


def fail(message: str, code: int = 2) -> NoReturn:
    """One line on stderr (a message that has several is joined) and exit with `code`."""
    print(f"grasp-viewer: error: {' '.join(message.split())}", file=sys.stderr)
    sys.exit(code)


if __name__ == "__main__":
    main()
