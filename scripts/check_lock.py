"""Which installed package differs from the lock (``requirements.lock``, pip's constraints format).

    .venv/bin/python scripts/check_lock.py                 # the venv running it against requirements.lock
    .venv/bin/python scripts/check_lock.py other.lock --quiet

Prints one line per locked package that is missing or installed at another version, and exit
status 1 if any is; 0 and one summary line if none. Local version labels are ignored (the lock's
``torch==2.13.0`` is met by the CPU build ``2.13.0+cpu``); packages the lock does not name (a CUDA
build's ``nvidia-*`` wheels) are not checked. ``scripts/setup.sh`` runs it after every set-up.
Standard library only, so it runs before anything else is installed.
"""

from __future__ import annotations

import argparse
import re
import sys
from importlib import metadata
from pathlib import Path

LOCK = Path(__file__).resolve().parent.parent / "requirements.lock"


def normalise(name: str) -> str:
    """A distribution name as PEP 503 compares it (``Jinja2`` = ``jinja2``, ``ruamel.yaml`` = ``ruamel-yaml``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def public(version: str) -> str:
    """A version without its local label (``2.13.0+cpu`` → ``2.13.0``)."""
    return version.split("+", 1)[0]


def read_lock(text: str, source: str = "the lock") -> dict[str, str]:
    """``name==version`` lines (comments and blank lines skipped) → {normalised name: version}."""
    pins = {}
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        match = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s;]+)", line)
        if match is None:
            raise ValueError(f"{source}, line {number}: expected 'name==version', got {raw!r}")
        pins[normalise(match[1])] = match[2]
    return pins


def installed_versions() -> dict[str, str]:
    """{normalised name: version} of every distribution this interpreter sees."""
    return {normalise(d.metadata["Name"]): d.version for d in metadata.distributions() if d.metadata["Name"]}


def differences(locked: dict[str, str], installed: dict[str, str]) -> list[str]:
    """One line per locked package that is missing or at another (public) version, sorted by name."""
    lines = []
    for name, version in sorted(locked.items()):
        have = installed.get(name)
        if have is None:
            lines.append(f"{name}: not installed (lock: {version})")
        elif public(have) != public(version):
            lines.append(f"{name}: installed {have}, lock {version}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("lock", nargs="?", type=Path, default=LOCK, help="the lock file (default: %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="print nothing when every package matches")
    args = parser.parse_args(argv)
    try:
        locked = read_lock(args.lock.read_text(), str(args.lock))
    except OSError as exc:
        print(f"check_lock: cannot read {args.lock} ({exc.strerror})", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"check_lock: {exc}", file=sys.stderr)
        return 2
    differing = differences(locked, installed_versions())
    for line in differing:
        print(f"differs from {args.lock.name}: {line}")
    if not differing and not args.quiet:
        print(f"lock: all {len(locked)} packages of {args.lock.name} installed at their locked versions")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
