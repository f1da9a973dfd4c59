"""What both command-line programs (``radarhd`` and ``radarsim``) share: the one place where
library errors become one-line messages and exit codes (the error types and the checks of output
paths live in ``radarcore.errors``, which libraries raise without importing typer).

Libraries raise their own errors (``ValueError`` subclasses such as ``DatasetError``,
``CfgError``, ``SceneError``; ``FileNotFoundError``; ``KeyboardInterrupt`` for Ctrl-C or
SIGTERM) and never ``typer.Exit``; a ``CommandApp`` wraps every command so that

- a user error (``USER_ERRORS``) prints ``<program>: <message>`` and exits 2,
- a ``PartialFailure`` (some of the work failed, the rest is kept) prints its message and exits 1,
- an interrupt prints what was kept and how to continue, and exits 130 (128 + the signal number
  when the interrupt carries ``signum``, e.g. 143 for SIGTERM),

while anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import functools
import signal
from collections.abc import Callable
from contextlib import contextmanager

import typer
from pydantic import ValidationError

from radarcore.errors import PartialFailure, warn  # noqa: F401 - warn: the CLIs' warning line

#: exceptions that mean "the input is wrong": one line, exit 2
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, FileNotFoundError, FileExistsError, IsADirectoryError,
                                                 NotADirectoryError, PermissionError, ImportError, KeyError)
USER_ERROR_EXIT = 2
PARTIAL_FAILURE_EXIT = 1
INTERRUPT_EXIT = 130  #: 128 + SIGINT


def fail(program: str, message: str, code: int = USER_ERROR_EXIT) -> None:
    """Print ``<program>: <message>`` in red on stderr and exit with ``code``."""
    typer.secho(f"{program}: {message}", err=True, fg="red")
    raise typer.Exit(code)


def _message(exc: BaseException) -> str:
    if isinstance(exc, ValidationError):
        return f"invalid options: {exc}"
    if isinstance(exc, KeyError):  # str(KeyError) is the quoted key
        return f"missing {exc.args[0]!r}" if exc.args else "missing key"
    return str(exc)


@contextmanager
def handled_errors(program: str, interrupted: str = "interrupted"):
    """Turn library errors into one-line messages and exit codes (see the module docstring).
    ``interrupted`` is the line printed on Ctrl-C / SIGTERM: what was kept, how to continue."""
    try:
        yield
    except (typer.Exit, typer.Abort):
        raise
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        typer.secho(f"{interrupted} ({signal.Signals(signum).name})", err=True)
        raise typer.Exit(128 + int(signum) if signum != signal.SIGINT else INTERRUPT_EXIT) from None
    except PartialFailure as exc:
        fail(program, str(exc), PARTIAL_FAILURE_EXIT)
    except USER_ERRORS as exc:
        fail(program, _message(exc))


class CommandApp(typer.Typer):
    """A ``typer.Typer`` whose commands all run inside ``handled_errors(program)``.

    A command may name its interrupt line: ``@app.command("train", interrupted="…")``.
    """

    def __init__(self, *args, program: str, **kwargs):
        kwargs.setdefault("rich_markup_mode", None)  # help texts are plain: "[dB]", "[m]" are units, not markup
        super().__init__(*args, **kwargs)
        self.program = program

    def command(self, *args, interrupted: str = "interrupted", **kwargs) -> Callable:
        register = super().command(*args, **kwargs)

        def decorator(function: Callable) -> Callable:
            @functools.wraps(function)
            def run(*a, **k):
                with handled_errors(self.program, interrupted):
                    return function(*a, **k)

            register(run)
            return function

        return decorator
