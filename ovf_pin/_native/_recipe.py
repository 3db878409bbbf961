"""How ``batch.cpp`` is compiled, and the record a build leaves beside its module.

The one description of the build, used by both builders: ``setup.py`` (at install, in the
isolated build environment whose ``pin`` wheel supplies the headers) and the first-use build
of :mod:`ovf_pin._native` (on the running ``pin`` wheel). Standard library only: ``setup.py``
loads this file by its path, where neither ovf_pin nor its dependencies can be imported.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

SOURCE = Path(__file__).with_name("batch.cpp")
"""The C++ source of the extension module ``ovf_pin._native._batch``."""

LIBRARIES = ("pinocchio_collision", "pinocchio_default", "coal")
"""The libraries the module links besides Boost.Python (all in the cmeel prefix's lib/)."""

WARNINGS = ("-Wall", "-Wextra")
"""Warnings on for ``batch.cpp``; the libraries' headers come in as system headers."""


class RecipeError(RuntimeError):
    """The build cannot be set up (missing headers, libraries); the message says what to add."""


def native_mode(environ: Mapping[str, str] = os.environ) -> str:
    """``OVF_PIN_NATIVE`` as ``"auto"``, ``"0"`` or ``"1"`` (unset or empty: ``"auto"``).

    Raises:
        RecipeError: For another value (the message lists the valid ones).
    """
    raw = environ.get("OVF_PIN_NATIVE", "auto")
    value = raw.strip().lower() or "auto"
    if value not in ("auto", "0", "1"):
        raise RecipeError(
            f"environment variable OVF_PIN_NATIVE={raw!r} is not valid; use one of auto|0|1 "
            "(auto: the compiled batch when it builds, 0: never, 1: require it), or unset it"
        )
    return value


@dataclass(frozen=True)
class Recipe:
    """What compiling and linking ``batch.cpp`` against one cmeel prefix takes.

    Attributes:
        prefix: The cmeel prefix of the ``pin`` wheel (its include/ and lib/).
        definitions: Compile definitions Pinocchio and Coal export to their users
            (``NAME`` or ``NAME=VALUE``).
        system_includes: Header folders of the libraries, passed as ``-isystem``.
        libraries: Library names to link (``-l``).
        pinocchio: ``PINOCCHIO_VERSION`` of the headers compiled against.
        coal: ``COAL_VERSION`` of the headers compiled against.
    """

    prefix: Path
    definitions: tuple[str, ...]
    system_includes: tuple[Path, ...]
    libraries: tuple[str, ...]
    pinocchio: str
    coal: str

    @property
    def library_dir(self) -> Path:
        """The folder of the libraries linked (the prefix's lib/)."""
        return self.prefix / "lib"

    def compile_args(self) -> list[str]:
        """Compiler options for ``batch.cpp`` (standard, optimisation, warnings, headers)."""
        args = ["-std=c++17", "-O3", "-DNDEBUG", "-g0", *WARNINGS]
        for folder in self.system_includes:
            args += ["-isystem", str(folder)]
        args += [f"-D{d}" for d in self.definitions]
        return args

    def versions(self) -> dict[str, str]:
        """The library versions this recipe compiles against, by Python module name."""
        return {"pinocchio": self.pinocchio, "coal": self.coal}


def find_prefix(pinocchio_file: str | os.PathLike[str] | None = None) -> Path:
    """The cmeel prefix (with include/pinocchio and lib/) of a ``pin`` wheel.

    Args:
        pinocchio_file: A file of the ``pinocchio`` Python package; by default the one that
            ``import pinocchio`` would load (found without importing it).

    Raises:
        RecipeError: When no Pinocchio headers are found next to that package.
    """
    if pinocchio_file is None:
        spec = importlib.util.find_spec("pinocchio")
        if spec is None or spec.origin is None:
            raise RecipeError(
                "the Python package 'pinocchio' is not installed: the compiled batch is built "
                "against the headers of the pip wheel 'pin' (pip install pin)"
            )
        pinocchio_file = spec.origin
    for parent in Path(pinocchio_file).resolve().parents:
        if (parent / "include" / "pinocchio").is_dir() and (parent / "lib").is_dir():
            return parent
    raise RecipeError(
        f"no Pinocchio headers next to {pinocchio_file}: the compiled batch needs the pip "
        "wheel 'pin' (which ships them)"
    )


def _definitions(prefix: Path) -> tuple[str, ...]:
    """The compile definitions Pinocchio and Coal export to their users (their CMake targets).

    They fix the layout of Pinocchio's types (e.g. BOOST_MPL_LIMIT_LIST_SIZE) and select its
    explicit template instantiations, so they must match the libraries' own build.
    """
    found: list[str] = []
    for name in ("pinocchio/pinocchioTargets.cmake", "coal/coalTargets.cmake"):
        path = prefix / "lib" / "cmake" / name
        if not path.is_file():
            raise RecipeError(f"missing {path}: cannot tell how Pinocchio was built")
        text = path.read_text()
        for block in re.findall(r'INTERFACE_COMPILE_DEFINITIONS "([^"]*)"', text):
            for item in block.split(";"):
                if item and "$<" not in item and item not in found:
                    found.append(item)
    return tuple(found)


def _header_version(path: Path, macro: str) -> str:
    """The string value of ``#define MACRO "x.y.z"`` in a configuration header."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise RecipeError(f"cannot read {path} ({exc}): the 'pin' wheel looks incomplete") from exc
    match = re.search(rf'#\s*define\s+{macro}\s+"([^"]+)"', text)
    if match is None:
        raise RecipeError(f"no {macro} in {path}: cannot tell which version the headers are")
    return match.group(1)


def recipe(prefix: Path) -> Recipe:
    """The recipe for the headers and libraries of one cmeel prefix.

    Raises:
        RecipeError: When Eigen, Boost.Python or the CMake description of Pinocchio is missing
            (the message names the wheel that ships it).
    """
    include = prefix / "include"
    eigen = include / "eigen3"
    if not (eigen / "Eigen").is_dir():
        raise RecipeError(
            f"no Eigen headers in {eigen}: install the 'cmeel-eigen' wheel (a dependency of "
            "ovf-pin)"
        )
    boost_python = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
    if not any((prefix / "lib").glob(f"lib{boost_python}.*")):
        raise RecipeError(
            f"no lib{boost_python} in {prefix / 'lib'}: install the 'cmeel-boost' wheel built for "
            f"this Python ({sys.version.split()[0]})"
        )
    return Recipe(
        prefix=prefix,
        definitions=_definitions(prefix),
        system_includes=(include, eigen),
        libraries=(*LIBRARIES, boost_python),
        pinocchio=_header_version(include / "pinocchio" / "config.hpp", "PINOCCHIO_VERSION"),
        coal=_header_version(include / "coal" / "config.hh", "COAL_VERSION"),
    )


# ---------------------------------------------------------------------- the build record
def record_path(module: Path) -> Path:
    """The record written beside a built module (``_batch<suffix>.json``)."""
    return module.with_name(module.name + ".json")


def file_digest(path: Path) -> tuple[int, str]:
    """(size in bytes, SHA-256 hex digest) of a file."""
    sha = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            sha.update(block)
    return path.stat().st_size, sha.hexdigest()


def write_record(module: Path, versions: dict[str, str]) -> Path:
    """Record a built module: its size and SHA-256, the source's and the library versions.

    Written atomically (a temporary file renamed) after the module itself is in place, so a
    module without a record, or with a record it does not match, is a damaged or unfinished
    build: a truncated module would crash the process with SIGBUS once mapped.

    Args:
        module: The built extension module.
        versions: The library versions it was compiled against (:meth:`Recipe.versions`).

    Returns:
        The record's path.
    """
    size, sha = file_digest(module)
    content = {
        "size": size,
        "sha256": sha,
        "source_sha256": file_digest(SOURCE)[1],
        "versions": dict(versions),
    }
    target = record_path(module)
    tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    with tmp.open("w") as fh:
        json.dump(content, fh, indent=1, sort_keys=True)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, target)
    return target


def read_record(module: Path) -> dict | None:
    """The record of a built module, or None when it is missing or unreadable."""
    try:
        content = json.loads(record_path(module).read_text())
    except (OSError, ValueError):
        return None
    keys = {"size": int, "sha256": str, "source_sha256": str, "versions": dict}
    if not isinstance(content, dict) or any(
        not isinstance(content.get(k), t) for k, t in keys.items()
    ):
        return None
    return content


def matches_record(module: Path, record: dict) -> bool:
    """Whether the module on disk is the file its record describes (size, then SHA-256)."""
    try:
        if module.stat().st_size != record["size"]:
            return False  # truncated: no need to read it
        return file_digest(module) == (record["size"], record["sha256"])
    except OSError:
        return False
