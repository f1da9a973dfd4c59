"""The error types every layer raises, and the checks of output paths before any work; no typer
(the command-line programs turn these into one-line messages and exit codes:
``radarapps.cli_support``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path


class PartialFailure(RuntimeError):
    """Some of the work failed and the rest was kept (e.g. trajectories of ``radarsim generate``)."""


class CommandError(ValueError):
    """A command's own check failed (an option that makes no sense, an output path that cannot be
    written); the message says what to change."""


def warn(program: str, message: str) -> None:
    """``<program>: warning: <message>`` on stderr; the command goes on."""
    print(f"{program}: warning: {message}", file=sys.stderr, flush=True)


def check_output_file(path: Path, option: str, beside: Path | None = None) -> None:
    """Raise ``CommandError`` unless the file ``option`` names can be written, before any work:
    ``path`` is a regular file or a new path (never a folder, device, pipe or socket, and never a
    symbolic link, which writing would replace), and the folder it goes in is writable.
    ``beside``: the path ``option`` names when ``path`` is a file written beside it (the CSV and
    plots beside ``--json r.json``); the message then names both."""
    path = Path(path)
    if path.is_symlink():
        problem = f"is a symbolic link (to {os.readlink(path)}), which writing would replace"
        fix = "give the path of a regular file or a new one"
    elif path.is_dir():
        problem, fix = "is a folder", f"give a file name, e.g. {path / 'report.json'}"
    elif path.exists() and not path.is_file():
        problem, fix = f"is {_kind(path)}, not a regular file", "give the path of a regular file or a new one"
    else:
        _check_can_create(path, path.parent, option)
        return
    if beside is None:
        raise CommandError(f"{option} {path}: {problem}; {fix}")
    raise CommandError(f"{option} {beside}: {path}, written beside it, {problem}; remove it or choose another "
                       f"{option}")


def check_output_dir(path: Path, option: str = "--out") -> None:
    """Raise ``CommandError`` unless the folder ``option`` names can be written, before any work:
    ``path`` is a folder (or a link to one) or a new path, and that folder, or its nearest existing
    ancestor, is a writable folder. Shared by ``radarhd`` and ``radarsim`` (``generate``)."""
    path = Path(path)
    if os.path.lexists(path) and not path.is_dir():
        raise CommandError(f"{option} {path}: is {_kind(path)}; give a folder")
    _check_can_create(path, path, option)


def _kind(path: Path) -> str:
    """What an existing ``path`` is, for a message (``"a file"``, ``"a character device"``, …)."""
    import stat

    mode = path.lstat().st_mode
    if stat.S_ISLNK(mode):
        return f"a symbolic link (to {os.readlink(path)})"
    kinds = ((stat.S_ISREG, "a file"), (stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket"))
    return next((name for test, name in kinds if test(mode)), "not a file")


def _check_can_create(path: Path, folder: Path, option: str) -> None:
    """``path`` can be created in ``folder`` or in its nearest existing ancestor: that is a folder
    in which a file can be made (tried, not inferred from permission bits: root passes
    ``os.access`` on ``/proc`` and ``/sys``, where nothing can be created)."""
    import tempfile

    ancestor = folder
    while not os.path.lexists(ancestor) and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise CommandError(f"{option} {path}: cannot be created, {ancestor} is {_kind(ancestor)}; choose another "
                           "path")
    try:
        if not os.access(ancestor, os.W_OK | os.X_OK):
            raise PermissionError(ancestor)
        handle, probe = tempfile.mkstemp(dir=ancestor, prefix=".write-test-")
    except OSError:
        raise CommandError(f"{option} {path}: {ancestor} is not writable; choose another path") from None
    os.close(handle)
    os.unlink(probe)
