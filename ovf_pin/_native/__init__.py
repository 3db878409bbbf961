"""Optional compiled batch of the Pinocchio/Coal calls of a lock-step step.

:mod:`ovf_pin.planners._lockstep` advances many OVF runs together; per step it makes ~20
Pinocchio and Coal calls per run, and through the Python bindings each call costs more than
the computation it asks for. ``batch.cpp`` makes the same calls (the same compiled code of
the Pinocchio libraries: the argument types of their explicit instantiations) for every run
of the batch in one call from Python. Results are bit for bit those of the Python calls
(``tests/test_native.py``), so maps give the same numbers with or without it.

``pip install`` builds it (``setup.py``, with the flags of :mod:`ovf_pin._native._recipe`)
into the extension module ``ovf_pin/_native/_batch<suffix>``, against the Pinocchio, Coal,
Boost.Python and Eigen headers of the ``pin`` / ``cmeel-eigen`` wheels of the build
environment, with ``-Wall -Wextra`` on ``batch.cpp`` (the libraries' headers as system
headers). Beside the module the build writes a record, ``_batch<suffix>.json``: the module's
size and SHA-256, the SHA-256 of ``batch.cpp`` and the Pinocchio and Coal versions it was
compiled against. :func:`load` uses the installed module when

* the module is the file its record describes; otherwise (truncated on disk, which would
  crash the process with SIGBUS once mapped, or no record) it is never loaded: that is a
  :class:`NativeBuildError` naming the file and saying to reinstall;
* and the running ``pinocchio.__version__`` and ``coal.__version__`` and ``batch.cpp`` are
  those it was built from. The versions come from the record, not from the module: the
  libraries' file names carry no version, so a module built against another Pinocchio would
  load and could crash at its first call.

Otherwise (ovf-pin installed with ``OVF_PIN_NATIVE=0``, ``pin`` upgraded since the install,
``batch.cpp`` edited in an editable install) it is built on first use, with one line on
stderr saying why: the same recipe, with the compiler of the machine (``$CXX``, else
``g++``), against the running wheels, into a cache folder (``$OVF_PIN_CACHE``, else
``$XDG_CACHE_HOME/ovf_pin``, else ``~/.cache/ovf_pin``) keyed by the source, the compiler
command and the versions; later processes load it from there. A cached module gets the same
record, and one that does not match it is compiled again. Its time counts as compilation
(:mod:`ovf_pin._compile_time`), not planning. This fallback is kept under
``OVF_PIN_NATIVE=1`` as well: it still gives the compiled batch, for the libraries that run.

Environment ``OVF_PIN_NATIVE``:

* unset or ``auto``: at install, build the module (no C++ compiler: the install fails and
  says so); at run time, use it when it loads or builds; otherwise warn once and use the
  Python loop;
* ``0``: at install, build without the module (an explicit choice); at run time, never use
  it (the Python loop);
* ``1``: at install, as ``auto``; at run time, require it (a damaged installed module or a
  failed first-use build raises :class:`NativeBuildError`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType

from ovf_pin import _compile_time
from ovf_pin._native import _recipe
from ovf_pin.errors import OvfPinError

__all__ = ["NativeBuildError", "build_flags", "load", "mode"]

_SOURCE = _recipe.SOURCE
_SUFFIX = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
_INSTALLED = Path(__file__).with_name(f"_batch{_SUFFIX}")
_MODULE_NAME = "ovf_pin._native._batch"
_REINSTALL = (
    "reinstall ovf-pin (pip install --force-reinstall --no-deps ovf-pin; in a source tree: "
    'pip install -e ".[all]")'
)
_CACHE: dict[str, ModuleType | None] = {}


class NativeBuildError(OvfPinError, RuntimeError):
    """The compiled batch could not be built or loaded (the message says why)."""


def mode() -> str:
    """``OVF_PIN_NATIVE`` as ``"auto"``, ``"0"`` or ``"1"``.

    Raises:
        NativeBuildError: For another value (the message lists the valid ones).
    """
    try:
        return _recipe.native_mode()
    except _recipe.RecipeError as exc:
        raise NativeBuildError(str(exc)) from exc


def _running_recipe() -> _recipe.Recipe:
    """The recipe for the running ``pin`` wheel (the first-use build)."""
    import pinocchio

    try:
        return _recipe.recipe(_recipe.find_prefix(pinocchio.__file__))
    except _recipe.RecipeError as exc:
        raise NativeBuildError(str(exc)) from exc


def _command(recipe: _recipe.Recipe) -> list[str]:
    """The first-use compiler command (without the output file) for ``recipe``."""
    cxx = os.environ.get("CXX") or "g++"
    if shutil.which(cxx) is None:
        raise NativeBuildError(f"no C++ compiler: {cxx!r} is not on PATH (set CXX)")
    # Python's symbols come from the process that loads the module, as setuptools links it.
    shared = ["-shared"]
    if sys.platform == "darwin":
        shared += ["-undefined", "dynamic_lookup"]
    lib = recipe.library_dir
    return [
        cxx,
        *recipe.compile_args(),
        "-fPIC",
        *shared,
        "-isystem",
        sysconfig.get_paths()["include"],
        str(_SOURCE),
        f"-L{lib}",
        *(f"-l{name}" for name in recipe.libraries),
        f"-Wl,-rpath,{lib}",
    ]


def build_flags() -> list[str]:
    """The compiler command (without the output file) of the first-use build of ``batch.cpp``."""
    return _command(_running_recipe())


def _cache_dir() -> Path:
    root = os.environ.get("OVF_PIN_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "ovf_pin"


def _verified(target: Path) -> bool:
    """Whether ``target`` exists and is the file its record describes (size and SHA-256).

    A module truncated on disk (a full disk, a killed copy) would be mapped and crash the
    process with SIGBUS on first use; a missing or different record means: build again.
    """
    record = _recipe.read_record(target)
    return record is not None and _recipe.matches_record(target, record)


def _running_versions() -> dict[str, str]:
    """The versions of the Pinocchio and Coal Python packages that run, by module name."""
    import coal
    import pinocchio

    return {"pinocchio": pinocchio.__version__, "coal": coal.__version__}


def _installed_refusal(path: Path) -> str:
    """Why the installed module at ``path`` is built again on first use ("" when it is not).

    Raises:
        NativeBuildError: When the module is damaged: it does not match its record, or has
            none (the message names the file and says to reinstall).
    """
    if not path.exists():
        return (
            "ovf-pin was installed without it: OVF_PIN_NATIVE=0 at install, or a source tree "
            "that pip did not build"
        )
    record = _recipe.read_record(path)
    if record is None:
        raise NativeBuildError(
            f"the installed compiled batch {path} has no readable record "
            f"{_recipe.record_path(path).name} beside it (a damaged or unfinished install); "
            f"{_REINSTALL}"
        )
    if not _recipe.matches_record(path, record):
        raise NativeBuildError(
            f"the installed compiled batch {path} is not the file its record "
            f"{_recipe.record_path(path).name} describes (damaged on disk, e.g. truncated); "
            f"{_REINSTALL}"
        )
    built = {k: record["versions"].get(k) for k in ("pinocchio", "coal")}
    running = _running_versions()
    if built != running:

        def say(v: Mapping[str, str | None]) -> str:
            return f"pinocchio {v['pinocchio']} and coal {v['coal']}"

        return f"the installed one was built against {say(built)}, this is {say(running)}"
    if record["source_sha256"] != _recipe.file_digest(_SOURCE)[1]:
        return f"{_SOURCE.name} changed since the install built it"
    return ""


def _load_file(target: Path, remedy: str) -> ModuleType:
    """Load the extension module in ``target`` (its dependencies: the imported Pinocchio's)."""
    import pinocchio  # noqa: F401  (loads the libraries the module links, by their names)

    spec = importlib.util.spec_from_file_location(_MODULE_NAME, target)
    if spec is None or spec.loader is None:
        raise NativeBuildError(f"cannot load {target}; {remedy}")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except (ImportError, OSError) as exc:
        raise NativeBuildError(f"cannot load {target} ({exc}); {remedy}") from exc
    return module


def _build(reason: str = "") -> ModuleType:
    """Build the module into the cache on first use (or load the cached one) and load it.

    Args:
        reason: Why the installed module is not used, said in the line printed when it
            compiles.
    """
    import pinocchio

    recipe = _running_recipe()
    flags = _command(recipe)
    key = hashlib.sha256()
    key.update(_SOURCE.read_bytes())
    key.update("\0".join(flags).encode())
    key.update(f"{pinocchio.__version__} {recipe.coal} {sys.version}".encode())
    folder = _cache_dir() / key.hexdigest()[:16]
    target = folder / f"_batch{_SUFFIX}"
    remedy = f"delete the folder {folder} (it is rebuilt on the next run)"
    try:
        import fcntl
    except ImportError as exc:  # not a POSIX system
        raise NativeBuildError("the native batch is built on POSIX systems only") from exc
    start = time.perf_counter()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / "lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # one process compiles, the others wait for it
            if not _verified(target):
                _compile(flags, folder, target, recipe.versions(), reason)
    except OSError as exc:
        raise NativeBuildError(
            f"the compiled batch's cache cannot be used ({exc}); {remedy}"
        ) from exc
    finally:
        _compile_time.add(time.perf_counter() - start)  # compiling, or waiting for it [s]
    return _load_file(target, remedy)


def _compile(
    flags: list[str], folder: Path, target: Path, versions: dict[str, str], reason: str
) -> None:
    """Compile into ``target`` and write its record, each atomically (temporary + rename)."""
    tmp = folder / f"_batch.{os.getpid()}.tmp{_SUFFIX}"
    why = f"; {reason}" if reason else ""
    print(f"ovf_pin: compiling the native lock-step batch (once, ~1 min{why}) ...",
          file=sys.stderr, flush=True)  # fmt: skip
    _recipe.record_path(target).unlink(missing_ok=True)
    done = subprocess.run([*flags, "-o", str(tmp)], capture_output=True, text=True, timeout=1200)
    if done.returncode != 0:
        tmp.unlink(missing_ok=True)
        tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-12:])
        raise NativeBuildError(f"compiling {_SOURCE.name} failed:\n{tail}")
    with tmp.open("rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, target)
    _recipe.write_record(target, versions)


def _load() -> ModuleType:
    """The installed module when it fits the running libraries, else the first-use build."""
    reason = _installed_refusal(_INSTALLED)
    if not reason:
        return _load_file(_INSTALLED, _REINSTALL)
    return _build(reason)


def load() -> ModuleType | None:
    """The compiled ``_batch`` module, or None (disabled, or not available under auto).

    Raises:
        NativeBuildError: When ``OVF_PIN_NATIVE=1`` and it cannot be loaded or built.
    """
    how = mode()
    if how == "0":
        return None
    if how in _CACHE:
        return _CACHE[how]
    try:
        module: ModuleType | None = _load()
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
