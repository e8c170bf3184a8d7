"""Checks of the paths a command will write, made before the long work that fills them."""

from __future__ import annotations

import tempfile
from pathlib import Path

from interpomdp.errors import ConfigError


def check_writable(path: str | Path, option: str, folder: bool) -> None:
    """Raise a one-line :class:`ConfigError` unless ``path`` can be written: a folder (``folder``)
    or a file that is there or can be created. Creates nothing."""
    path = Path(path)
    where = f"{option} {path}"
    if folder and path.exists() and not path.is_dir():
        raise ConfigError(f"{where}: is a file, not a folder")
    if not folder and path.is_dir():
        raise ConfigError(f"{where}: is a folder, not a file")
    existing = next(p for p in (path, *path.parents) if p.exists() or p == p.parent)
    if existing != path and not existing.is_dir():
        raise ConfigError(f"{where}: lies under the file {existing}")
    probe = existing if existing.is_dir() else existing.parent
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise ConfigError(f"{where}: cannot write in {probe} ({exc.strerror or exc})") from None
