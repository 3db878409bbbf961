"""Atomic file writes: a reader sees the old file or the new one, never a torn one.

Every file ovf_pin writes goes through :func:`atomic_path`: the content is written to a
temporary file in the same folder, flushed and fsynced, renamed over the target with
``os.replace`` (atomic on POSIX and Windows), and the folder is fsynced so the rename itself
survives a power cut. A killed writer leaves at most a hidden ``.<name>.*.tmp<suffix>`` file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "fsync_dir", "write_bytes_atomic", "write_text_atomic"]


def fsync_dir(folder: str | Path) -> None:
    """Flush a folder's entries (a rename in it) to disk; a no-op where unsupported."""
    try:
        fd = os.open(str(folder), os.O_RDONLY)
    except OSError:  # e.g. Windows cannot open folders
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on a clean exit it replaces ``path`` atomically.

    The temporary file sits in the folder of ``path`` and keeps its suffix, so writers that
    pick a format by suffix (matplotlib's ``savefig``) work. On an exception the temporary
    file is removed and ``path`` is left as it was.

    Args:
        path: The final file.

    Yields:
        The temporary file path (it exists, empty).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():  # say so for the final path, not for the temporary name
        raise FileNotFoundError(errno.ENOENT, "directory does not exist", str(folder))
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=folder
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with tmp.open("rb+") as fh:
            os.fsync(fh.fileno())
        # mkstemp makes the file 0600; give it the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    fsync_dir(folder)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def write_text_atomic(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (``newline`` untranslated); return ``path``."""
    return write_bytes_atomic(path, text.encode(encoding))
