"""What both command-line programs (``radarhd`` and ``radarsim``) share: the one place where
library errors become one-line messages and exit codes, the warning line, and a check of output
paths before any work.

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
from pathlib import Path

import typer
from pydantic import ValidationError

#: exceptions that mean "the input is wrong": one line, exit 2
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, FileNotFoundError, FileExistsError, IsADirectoryError,
                                                 NotADirectoryError, PermissionError, ImportError, KeyError)
USER_ERROR_EXIT = 2
PARTIAL_FAILURE_EXIT = 1
INTERRUPT_EXIT = 130  #: 128 + SIGINT


class PartialFailure(RuntimeError):
    """Some of the work failed and the rest was kept (e.g. trajectories of ``radarsim generate``)."""


class CommandError(ValueError):
    """A command's own check failed (an option that makes no sense, an output path that cannot be
    written); the message says what to change."""


def fail(program: str, message: str, code: int = USER_ERROR_EXIT) -> None:
    """Print ``<program>: <message>`` in red on stderr and exit with ``code``."""
    typer.secho(f"{program}: {message}", err=True, fg="red")
    raise typer.Exit(code)


def warn(program: str, message: str) -> None:
    typer.secho(f"{program}: warning: {message}", err=True, fg="yellow")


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


def check_writable(path: Path, option: str, folder: bool = False) -> None:
    """Raise ``CommandError`` unless ``path`` (a file, or a folder with ``folder``) can be written,
    before any work: it is not the wrong kind, and its nearest existing ancestor is a writable
    folder."""
    import os

    path = Path(path)
    if path.exists():
        if folder and not path.is_dir():
            raise CommandError(f"{option} {path}: is a file; give a folder")
        if not folder and path.is_dir():
            raise CommandError(f"{option} {path}: is a folder; give a file name, e.g. {path / 'report.json'}")
    ancestor = path if folder and path.is_dir() else path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise CommandError(f"{option} {path}: cannot be created, {ancestor} is a file; choose another path")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise CommandError(f"{option} {path}: {ancestor} is not writable; choose another path")
