"""Damaged numba cache files: found and removed before numba reads them.

The planners' kernels are compiled by numba with ``cache=True``: each function's index
(``*.nbi``) and compiled code (``*.nbc``) live in the ``__pycache__`` folder beside its module
(or under ``$NUMBA_CACHE_DIR``). Numba unpickles them without a check, so a file truncated by
a full disk or a killed write makes every later run fail with ``UnpicklingError`` (or
``EOFError``), naming neither the file nor the folder.

:func:`cache_error_message` recognises an error raised in numba's cache loader (also in a
worker process) and, through :func:`repair`, deletes the entries that are not complete pickles
(it walks their pickle opcodes without running any), so that numba compiles those functions
again; the message says so, or names the folders to delete when that fails. The check is
not run on every start: walking the opcodes of all cache files takes seconds.

Numba keys a function's cache by the content of the file that defines it only, but a
compiled function carries the code of the functions it calls from other files: after a
change to ``_kernel.py`` alone, the engine in ``_lockstep.py`` would load its old compiled
code. :func:`ensure_fresh`, run when the package is imported, deletes every ovf_pin cache
entry when the package's sources differ from those the entries were compiled from (one
SHA-256 of the modules that use numba, kept beside the entries), so that numba compiles
them again.
"""

from __future__ import annotations

import hashlib
import io
import os
import pickletools
import re
import sys
import traceback
from pathlib import Path

__all__ = [
    "cache_error_message",
    "cache_folders",
    "damaged_entries",
    "ensure_fresh",
    "repair",
    "sources_digest",
]

_PACKAGE = Path(__file__).resolve().parent
_LOADER = "numba/core/caching.py"


def cache_folders() -> list[Path]:
    """The folders that may hold numba cache files of ovf_pin's modules."""
    folders = sorted({p.parent for p in _PACKAGE.rglob("__pycache__/*.nbi")})
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root and Path(root).is_dir():
        folders += sorted({p.parent for p in Path(root).rglob("*.nbi") if "ovf_pin" in str(p)})
    return folders


#: Beside the cache entries: the SHA-256 of the sources they were compiled from.
_STAMP = "ovf_pin_sources.sha256"


#: A module whose functions numba may compile: it imports numba or defines a field law.
_COMPILED_SOURCE = re.compile(rb"^\s*(import numba|from numba|@field_law)", re.M)


def sources_digest(package: Path = _PACKAGE) -> str:
    """SHA-256 of the package's compiled sources: the ``*.py`` that use numba, in order.

    A compiled function can only call functions compiled by numba, which live in modules
    that import it (or define a field law with ``@field_law``); relative paths and contents
    go into the digest. Modules that only mention numba (documentation, the command line)
    do not: editing them leaves the cache valid.
    """
    sha = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        text = path.read_bytes()
        if not _COMPILED_SOURCE.search(text):
            continue
        sha.update(path.relative_to(package).as_posix().encode())
        sha.update(b"\0")
        sha.update(text)
        sha.update(b"\0")
    return sha.hexdigest()


def ensure_fresh(package: Path = _PACKAGE) -> int:
    """Delete ovf_pin's numba cache entries if they were compiled from other sources.

    Returns:
        The number of entries (``*.nbi`` and ``*.nbc`` files) deleted. A package folder
        that cannot be written (a read-only install) is left as it is.
    """
    stamp = package / "__pycache__" / _STAMP
    digest = sources_digest(package)
    try:
        if stamp.read_text().strip() == digest:
            return 0
    except OSError:
        pass
    removed = 0
    try:
        for entry in [*package.rglob("__pycache__/*.nbi"), *package.rglob("__pycache__/*.nbc")]:
            entry.unlink(missing_ok=True)
            removed += 1
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_name(f"{_STAMP}.{os.getpid()}.tmp")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        pass
    return removed


def _pickles_end(data: bytes, start: int = 0) -> int:
    """Offset just past the complete pickle that starts at ``start``.

    Raises:
        ValueError: The bytes are not a complete pickle (truncated, or not pickle opcodes).
    """
    stream = io.BytesIO(data)
    stream.seek(start)
    for op, _, pos in pickletools.genops(stream):
        if op.name == "STOP":
            return pos + 1
    raise ValueError("no STOP opcode")


def _intact(path: Path) -> bool:
    """Whether a ``.nbi`` (two pickles) or ``.nbc`` (one pickle) file is complete."""
    try:
        data = path.read_bytes()
        end = _pickles_end(data)
        if path.suffix == ".nbi":
            end = _pickles_end(data, end)
        return end == len(data)
    except (OSError, ValueError):
        return False


def damaged_entries(folder: Path) -> list[Path]:
    """Index files (``*.nbi``) in ``folder`` whose index or any compiled file is damaged."""
    out = []
    for index in sorted(folder.glob("*.nbi")):
        stem = index.name[: -len(".nbi")]
        if not _intact(index) or not all(_intact(p) for p in folder.glob(f"{stem}.*.nbc")):
            out.append(index)
    return out


def repair() -> list[Path]:
    """Delete damaged numba cache entries of ovf_pin (numba compiles them again).

    Returns:
        The folders where entries were deleted (a note goes to stderr for each).

    Raises:
        OvfPinError: A damaged entry that cannot be deleted (read-only install); the message
            names the folder to delete.
    """
    from ovf_pin.errors import OvfPinError

    repaired = []
    for folder in cache_folders():
        bad = damaged_entries(folder)
        if not bad:
            continue
        for index in bad:
            stem = index.name[: -len(".nbi")]
            try:
                for path in [index, *folder.glob(f"{stem}.*.nbc")]:
                    path.unlink(missing_ok=True)
            except OSError as exc:
                raise OvfPinError(
                    f"numba's cache in {folder} is damaged ({index.name}) and cannot be "
                    f"repaired here ({exc}); delete the *.nbi and *.nbc files in {folder}"
                ) from None
        print(
            f"ovf_pin: removed {len(bad)} damaged numba cache entr"
            f"{'y' if len(bad) == 1 else 'ies'} in {folder}; they are compiled again",
            file=sys.stderr,
        )
        repaired.append(folder)
    return repaired


def _from_numba_cache(exc: BaseException) -> bool:
    """Whether ``exc`` (or an error it was raised from, e.g. in a worker) left numba's cache."""
    seen: BaseException | None = exc
    while seen is not None:
        frames = traceback.extract_tb(seen.__traceback__)
        if any(f.filename.replace("\\", "/").endswith(_LOADER) for f in frames):
            return True
        if _LOADER in str(seen):  # a worker's traceback, as text (concurrent.futures)
            return True
        seen = seen.__cause__ or seen.__context__
    return False


def cache_error_message(exc: BaseException) -> str | None:
    """What to do about an error raised in numba's cache loader, else ``None``.

    The damaged entries are deleted when they can be (:func:`repair`); otherwise the message
    names the folders to delete.
    """
    if not _from_numba_cache(exc):
        return None
    what = f"numba's compiled-kernel cache is damaged ({type(exc).__name__}: {exc})"
    try:
        repaired = repair()
    except Exception as err:
        repaired, what = [], f"{what}; {err}"
    if repaired:
        return (
            f"{what}; its damaged entries in {', '.join(map(str, repaired))} were deleted: run "
            "the command again, a map with --resume (the kernels are compiled again, ~1.5 min)"
        )
    folders = ", ".join(str(f) for f in cache_folders()) or str(_PACKAGE / "**" / "__pycache__")
    return (
        f"{what}; delete the *.nbi and *.nbc files in {folders} (they are compiled again on "
        "the next run)"
    )
