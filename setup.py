"""The build of ovf-pin's compiled lock-step batch, ``ovf_pin._native._batch``.

The project's metadata is in pyproject.toml; this file adds the one extension module.
``ovf_pin/_native/batch.cpp`` is compiled against the headers and libraries of the ``pin``
wheel of the build environment (``[build-system] requires``), with the flags of
``ovf_pin/_native/_recipe.py`` (the same as the first-use build of ``ovf_pin._native``). A
record beside the module (``_batch<suffix>.json``) gives its SHA-256 and the Pinocchio and
Coal versions it was compiled against: ``ovf_pin._native.load`` checks both before loading
it. ``OVF_PIN_NATIVE=0`` builds ovf-pin without the module.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path
from types import ModuleType

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CompileError, LinkError, PlatformError

ROOT = Path(__file__).resolve().parent
EXTENSION = "ovf_pin._native._batch"
OPT_OUT = (
    "or install ovf-pin without it: OVF_PIN_NATIVE=0 pip install ... (plans then call "
    "Pinocchio through its Python bindings: the same results, slower)"
)


def _load_recipe() -> ModuleType:
    """``ovf_pin/_native/_recipe.py``, loaded by its path (ovf_pin is not importable here)."""
    path = ROOT / "ovf_pin" / "_native" / "_recipe.py"
    spec = importlib.util.spec_from_file_location("_ovf_pin_recipe", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"error: cannot load {path}: is the source tree complete?")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


recipe = _load_recipe()


class BuildBatch(build_ext):
    """``build_ext`` with the recipe's flags and the record beside the module.

    It says what to install when there is no C++ compiler, and in an editable install it
    copies the record into the source tree with the module.
    """

    def finalize_options(self) -> None:
        """Always compile (``force``)."""
        super().finalize_options()
        self.force = True  # the record describes this build: never keep an older module

    def build_extension(self, ext: Extension) -> None:
        """Compile ``ext`` with the recipe of the build environment's ``pin``, then record it."""
        if sys.platform == "win32":
            raise PlatformError(
                "ovf-pin's compiled batch builds on Linux and macOS only; " + OPT_OUT
            )
        try:
            found = recipe.recipe(recipe.find_prefix())
        except recipe.RecipeError as exc:
            raise PlatformError(f"cannot build ovf-pin's compiled batch: {exc}") from exc
        self._check_compiler()
        origin = "@loader_path" if sys.platform == "darwin" else "$ORIGIN"
        ext.extra_compile_args = found.compile_args()
        ext.library_dirs = [str(found.library_dir)]
        ext.libraries = list(found.libraries)
        # Installed in site-packages/ovf_pin/_native, beside site-packages/cmeel.prefix; in
        # an editable install the libraries are those the imported pinocchio has loaded.
        ext.extra_link_args = [f"-Wl,-rpath,{origin}/../../cmeel.prefix/lib"]
        try:
            super().build_extension(ext)
        except (CompileError, LinkError) as exc:
            raise CompileError(
                f"building ovf-pin's compiled batch ({recipe.SOURCE.name}) failed ({exc}; the "
                "compiler's messages are above); check that the C++ compiler works and "
                f"supports C++17, {OPT_OUT}"
            ) from exc
        recipe.write_record(Path(self.get_ext_fullpath(ext.name)), found.versions())

    def _check_compiler(self) -> None:
        """Raise, with what to install, when the C++ compiler is not on PATH."""
        command = getattr(self.compiler, "compiler_so_cxx", None) or getattr(
            self.compiler, "compiler_cxx", None
        )
        if not command:
            return  # not a Unix compiler: let it speak for itself
        if shutil.which(command[0]) is None:
            raise PlatformError(
                f"no C++ compiler: {command[0]!r} is not on PATH, and ovf-pin compiles its "
                f"lock-step batch ({recipe.SOURCE.name}) at install. Install one (Debian, "
                "Ubuntu: apt-get install g++; Fedora: dnf install gcc-c++; macOS: "
                "xcode-select --install) or name it in the environment variable CXX, " + OPT_OUT
            )

    def copy_extensions_to_source(self) -> None:
        """Copy the modules and their records into the source tree (editable installs)."""
        super().copy_extensions_to_source()
        for built, inplace in self._module_pairs():
            self.copy_file(str(recipe.record_path(built)), str(recipe.record_path(inplace)))

    def _module_pairs(self) -> list[tuple[Path, Path]]:
        """(module in the build folder, its place in the source tree) of each extension."""
        build_py = self.get_finalized_command("build_py")
        pairs = []
        for ext in self.extensions:
            inplace, regular = self._get_inplace_equivalent(build_py, ext)
            pairs.append((Path(regular), Path(inplace)))
        return pairs

    def _is_module(self, path: str) -> bool:
        names = {
            Path(self.get_ext_filename(self.get_ext_fullname(e.name))).name for e in self.extensions
        }
        return Path(path).name in names

    def get_outputs(self) -> list[str]:
        """The built files, records included."""
        outputs = super().get_outputs()
        return outputs + [str(recipe.record_path(Path(p))) for p in outputs if self._is_module(p)]

    def get_output_mapping(self) -> dict[str, str]:
        """Built file -> its place in the source tree (editable installs), records included."""
        mapping = super().get_output_mapping()
        records = {
            str(recipe.record_path(Path(k))): str(recipe.record_path(Path(v)))
            for k, v in mapping.items()
            if self._is_module(k)
        }
        return {**mapping, **records}


try:
    MODE = recipe.native_mode()
except recipe.RecipeError as exc:
    raise SystemExit(f"error: {exc}") from exc
if MODE == "0":
    print("ovf-pin: OVF_PIN_NATIVE=0: building without the compiled lock-step batch")
    EXTENSIONS = []
else:
    EXTENSIONS = [Extension(EXTENSION, sources=["ovf_pin/_native/batch.cpp"], language="c++")]

setup(ext_modules=EXTENSIONS, cmdclass={"build_ext": BuildBatch})
