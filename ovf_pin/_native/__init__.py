"""Optional compiled batch of the Pinocchio/Coal calls of a lock-step step.

:mod:`ovf_pin.planners._lockstep` advances many OVF runs together; per step it makes ~20
Pinocchio and Coal calls per run, and through the Python bindings each call costs more than
the computation it asks for. ``batch.cpp`` makes the same calls (the same compiled code of
the Pinocchio libraries: the argument types of their explicit instantiations) for every run
of the batch in one call from Python. Results are bit for bit those of the Python calls
(``tests/test_native.py``), so maps give the same numbers with or without it.

The module is compiled on first use against the Pinocchio, Coal, Boost.Python and Eigen
headers that the installed ``pin`` / ``cmeel-eigen`` wheels ship, with the C++ compiler of
the machine (``$CXX``, else ``g++``), into a cache folder (``$OVF_PIN_CACHE``, else
``$XDG_CACHE_HOME/ovf_pin``, else ``~/.cache/ovf_pin``) keyed by the source, the compiler
flags and the versions; later processes load it from there. Beside the module a sidecar
(``_batch*.so.sha256``, written atomically after a successful build) records its size and
SHA-256: a module that does not match it (truncated on disk, which would crash the process
with SIGBUS when loaded) is compiled again. Environment ``OVF_PIN_NATIVE``:

* unset or ``auto``: use it when it builds; otherwise warn once and use the Python loop;
* ``0``: never use it (the Python loop);
* ``1``: require it (a failed build raises :class:`NativeBuildError`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import warnings
from pathlib import Path
from types import ModuleType

from ovf_pin.errors import OvfPinError

__all__ = ["NativeBuildError", "build_flags", "load", "mode"]

_SOURCE = Path(__file__).with_name("batch.cpp")
_CACHE: dict[str, ModuleType | None] = {}


class NativeBuildError(OvfPinError, RuntimeError):
    """The compiled batch could not be built or loaded (the message says why)."""


def mode() -> str:
    """``OVF_PIN_NATIVE`` as ``"auto"``, ``"0"`` or ``"1"``.

    Raises:
        NativeBuildError: For another value (the message lists the valid ones).
    """
    raw = os.environ.get("OVF_PIN_NATIVE", "auto")
    value = raw.strip().lower() or "auto"
    if value not in ("auto", "0", "1"):
        raise NativeBuildError(
            f"environment variable OVF_PIN_NATIVE={raw!r} is not valid; use one of auto|0|1 "
            "(auto: the compiled batch when it builds, 0: never, 1: require it), or unset it"
        )
    return value


def _prefix() -> Path:
    """The cmeel prefix of the installed ``pin`` wheel (include/, lib/)."""
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        if (parent / "include" / "pinocchio").is_dir() and (parent / "lib").is_dir():
            return parent
    raise NativeBuildError(
        f"no Pinocchio headers next to {pinocchio.__file__}: the compiled batch needs the "
        "pip wheel 'pin' (which ships them)"
    )


def _definitions(prefix: Path) -> list[str]:
    """The compile definitions Pinocchio and Coal export to their users (their CMake targets).

    They fix the layout of Pinocchio's types (e.g. BOOST_MPL_LIMIT_LIST_SIZE) and select its
    explicit template instantiations, so they must match the libraries' own build.
    """
    found: list[str] = []
    for name in ("pinocchio/pinocchioTargets.cmake", "coal/coalTargets.cmake"):
        path = prefix / "lib" / "cmake" / name
        if not path.is_file():
            raise NativeBuildError(f"missing {path}: cannot tell how Pinocchio was built")
        text = path.read_text()
        for block in re.findall(r'INTERFACE_COMPILE_DEFINITIONS "([^"]*)"', text):
            for item in block.split(";"):
                if item and "$<" not in item and item not in found:
                    found.append(item)
    return found


def build_flags() -> list[str]:
    """The compiler command (without the output file) that builds ``batch.cpp``."""
    prefix = _prefix()
    eigen = prefix / "include" / "eigen3"
    if not (eigen / "Eigen").is_dir():
        raise NativeBuildError(
            f"no Eigen headers in {eigen}: install the 'cmeel-eigen' wheel (a dependency of "
            "ovf-pin)"
        )
    cxx = os.environ.get("CXX") or "g++"
    if shutil.which(cxx) is None:
        raise NativeBuildError(f"no C++ compiler: {cxx!r} is not on PATH (set CXX)")
    py = f"{sys.version_info.major}{sys.version_info.minor}"
    lib = prefix / "lib"
    return [
        cxx,
        "-O3",
        "-DNDEBUG",
        "-std=c++17",
        "-fPIC",
        "-shared",
        "-w",
        *(f"-D{d}" for d in _definitions(prefix)),
        f"-I{prefix / 'include'}",
        f"-I{eigen}",
        f"-I{sysconfig.get_paths()['include']}",
        str(_SOURCE),
        f"-L{lib}",
        "-lpinocchio_collision",
        "-lpinocchio_default",
        "-lcoal",
        f"-lboost_python{py}",
        f"-Wl,-rpath,{lib}",
    ]


def _cache_dir() -> Path:
    root = os.environ.get("OVF_PIN_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "ovf_pin"


def _digest(path: Path) -> str:
    """``"SIZE SHA256"`` of a file (what its sidecar records)."""
    sha = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            sha.update(block)
    return f"{path.stat().st_size} {sha.hexdigest()}"


def _sidecar(target: Path) -> Path:
    return target.with_name(target.name + ".sha256")


def _verified(target: Path) -> bool:
    """Whether ``target`` is the file its sidecar describes (size and SHA-256).

    A module truncated on disk (a full disk, a killed copy) would be mapped and crash the
    process with SIGBUS on first use; a missing or different sidecar means: build again.
    """
    try:
        return target.is_file() and _sidecar(target).read_text().strip() == _digest(target)
    except OSError:
        return False


def _build() -> ModuleType:
    import pinocchio

    flags = build_flags()
    key = hashlib.sha256()
    key.update(_SOURCE.read_bytes())
    key.update("\0".join(flags).encode())
    key.update(f"{pinocchio.__version__} {sys.version}".encode())
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    folder = _cache_dir() / key.hexdigest()[:16]
    target = folder / f"_batch{suffix}"
    remedy = f"delete the folder {folder} (it is rebuilt on the next run)"
    try:
        import fcntl
    except ImportError as exc:  # not a POSIX system
        raise NativeBuildError("the native batch is built on POSIX systems only") from exc
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / "lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # one process compiles, the others wait for it
            if not _verified(target):
                _compile(flags, folder, target, suffix)
    except OSError as exc:
        raise NativeBuildError(
            f"the compiled batch's cache cannot be used ({exc}); {remedy}"
        ) from exc
    spec = importlib.util.spec_from_file_location("ovf_pin._native._batch", target)
    if spec is None or spec.loader is None:
        raise NativeBuildError(f"cannot load {target}; {remedy}")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except (ImportError, OSError) as exc:
        raise NativeBuildError(f"cannot load {target} ({exc}); {remedy}") from exc
    return module


def _compile(flags: list[str], folder: Path, target: Path, suffix: str) -> None:
    """Compile into ``target`` and write its sidecar, each atomically (temporary + rename)."""
    tmp = folder / f"_batch.{os.getpid()}.tmp{suffix}"
    print("ovf_pin: compiling the native lock-step batch (once, ~1 min) ...",
          file=sys.stderr, flush=True)  # fmt: skip
    _sidecar(target).unlink(missing_ok=True)
    done = subprocess.run([*flags, "-o", str(tmp)], capture_output=True, text=True, timeout=1200)
    if done.returncode != 0:
        tmp.unlink(missing_ok=True)
        tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-12:])
        raise NativeBuildError(f"compiling {_SOURCE.name} failed:\n{tail}")
    with tmp.open("rb") as fh:
        os.fsync(fh.fileno())
    digest = _digest(tmp)
    os.replace(tmp, target)
    side = folder / f"sidecar.{os.getpid()}.tmp"
    with side.open("w") as fh:
        fh.write(digest + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(side, _sidecar(target))


def load() -> ModuleType | None:
    """The compiled ``_batch`` module, or None (disabled, or the build failed under auto).

    Raises:
        NativeBuildError: When ``OVF_PIN_NATIVE=1`` and it cannot be built or loaded.
    """
    how = mode()
    if how == "0":
        return None
    if how in _CACHE:
        return _CACHE[how]
    try:
        module: ModuleType | None = _build()
    except (NativeBuildError, OSError, ImportError, subprocess.TimeoutExpired) as exc:
        if how == "1":
            raise NativeBuildError(str(exc)) from exc
        warnings.warn(
            f"ovf_pin: the native lock-step batch is not available ({exc}); maps use the "
            "Python loop (same results, slower). Set OVF_PIN_NATIVE=0 to silence this.",
            RuntimeWarning,
            stacklevel=2,
        )
        module = None
    _CACHE[how] = module
    return module
