"""Files written whole or not at all: a temp file beside the target, renamed onto it.

Every result the project writes (``summary.json``, ``policy.pt``, figures, GIFs, evaluation
tables) goes through :func:`atomic_path`, so an interrupted run never leaves a half-written
file where a finished one is expected.

Examples:
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "out.txt"
    >>> write_text(target, "done\\n")
    >>> target.read_text()
    'done\\n'
"""

from __future__ import annotations

import contextlib
import json
import os
import uuid
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temp path beside ``path`` to write to, moved onto ``path`` if the block succeeds.

    The parent folder is created if missing. The temp file keeps ``path``'s suffix (writers
    such as matplotlib and PIL pick the format from it) and is removed if the block fails.

    Examples:
        >>> import tempfile, pathlib
        >>> target = pathlib.Path(tempfile.mkdtemp()) / "a" / "b.txt"
        >>> with atomic_path(target) as tmp:
        ...     _ = tmp.write_text("x")
        >>> target.read_text(), sorted(p.name for p in target.parent.iterdir())
        ('x', ['b.txt'])
    """
    path = Path(path).absolute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{uuid.uuid4().hex[:12]}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically.

    Examples:
        >>> import tempfile
        >>> target = Path(tempfile.mkdtemp()) / "new" / "note.txt"  # the folder is made
        >>> write_text(target, "hello")
        >>> target.read_text()
        'hello'
    """
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json(path: str | os.PathLike, payload: dict) -> None:
    """Write ``payload`` as indented, key-sorted JSON to ``path`` atomically.

    Examples:
        >>> import tempfile
        >>> target = Path(tempfile.mkdtemp()) / "summary.json"
        >>> write_json(target, {"b": 1, "a": 2})
        >>> target.read_text().splitlines()  # keys sorted, indented by 2
        ['{', '  "a": 2,', '  "b": 1', '}']
    """
    write_text(path, json.dumps(payload, indent=2, sort_keys=True) + "\n")
