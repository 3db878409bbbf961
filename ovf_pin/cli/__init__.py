"""The ``ovf-pin`` command line: one module per subcommand (plan, verify, map, show, ...).

``ovf-pin plan [SCENARIO] [--method ovf] [--target X Y] [--json] [--out FILE] [--tf SECONDS]``
plans one trajectory; SCENARIO is a TOML file or a bundled name (default ``case1``).

Exit status: 0 when the plan succeeds, 1 when planning ends with a failure status (the reason
is printed) or a run is interrupted (Ctrl-C), 2 on invalid input (the message says what to
fix). No other status: an unexpected error in ovf-pin itself prints a one-line message asking
to report it (exit 1); ``--debug`` or ``OVF_PIN_DEBUG=1`` adds its traceback.

Building the parser imports no planner: Pinocchio, numba, matplotlib, meshcat and Ray load
when a subcommand runs that needs them, so ``ovf-pin --help`` is quick.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable, Sequence

from ovf_pin import __version__, _jit_cache, _native
from ovf_pin.cli import compile as compile_command
from ovf_pin.cli import figures, plan, show, verify
from ovf_pin.cli import map as map_command
from ovf_pin.errors import OvfPinError

__all__ = ["build_parser", "main"]

#: The subcommands in the order ``--help`` lists them: name -> (add its parser, run it).
_SUBCOMMANDS = {
    "plan": (plan.add_parser, plan.run),
    "verify": (verify.add_parser, verify.run),
    "map": (map_command.add_parser, map_command.run),
    "show": (show.add_parser, show.run),
    "figures": (figures.add_parser, figures.run),
    "compile": (compile_command.add_parser, compile_command.run),
}

#: What runs each subcommand: its arguments -> the exit status.
_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    name: run for name, (_, run) in _SUBCOMMANDS.items()
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ovf-pin``."""
    parser = argparse.ArgumentParser(
        prog="ovf-pin",
        description=(
            "Collision-free trajectory planning for manipulators on free-floating satellites "
            "(obstacle vector field method of Rybus 2022, with APF and RRT baselines)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"ovf-pin {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the Python traceback of an unexpected error (or set OVF_PIN_DEBUG=1)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for add_parser, _ in _SUBCOMMANDS.values():
        add_parser(sub)
    return parser


def _tolerant_output() -> None:
    """Let stdout and stderr write what their encoding lacks (δ, Π_Γ) as escapes.

    Under ``PYTHONIOENCODING=ascii`` or a Latin-1 terminal, printing a finished map's summary
    would otherwise raise UnicodeEncodeError after the work is done.
    """
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is None or getattr(stream, "errors", "strict") != "strict":
            continue
        try:
            reconfigure(errors="backslashreplace")
        except (ValueError, OSError):  # a closed or detached stream: leave it as it is
            pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ovf-pin`` console script.

    Returns:
        The exit status: 0, 1 or 2 (see the module docstring). Argument errors exit 2 through
        ``argparse`` (``SystemExit``).
    """
    _tolerant_output()
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug or os.environ.get("OVF_PIN_DEBUG", "") not in ("", "0")
    try:
        _native.mode()  # a bad OVF_PIN_NATIVE is refused before any work
        return _COMMANDS[args.command](args)
    except OvfPinError as exc:
        print(f"ovf-pin: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an output file that cannot be written
        print(f"ovf-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\novf-pin: interrupted", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug in ovf_pin itself: say so, keep the exit status 1
        cache = _jit_cache.cache_error_message(exc)
        if cache is not None:  # a damaged numba cache, not a bug: the message says what to do
            print(f"ovf-pin: error: {cache}", file=sys.stderr)
            return 2
        if debug:
            traceback.print_exc()
        text = str(exc).splitlines()[0][:300] if str(exc) else ""
        print(
            f"ovf-pin: internal error: {type(exc).__name__}: {text}\n"
            "  This is a bug in ovf-pin; please report it with the command line"
            + (
                " and the traceback above."
                if debug
                else " (add --debug, or set OVF_PIN_DEBUG=1, for the traceback)."
            ),
            file=sys.stderr,
        )
        return 1
