"""Wall time this process has spent compiling code: numba kernels and the compiled batch.

Planning times exclude it. The first plan in a fresh environment compiles the planners'
numba kernels (about two minutes; later processes load them from numba's cache) and,
when the installed extension does not match the running Pinocchio, the compiled batch; that
time is reported as ``compile_time_s``, beside ``planning_time_s``, never inside it.

:func:`total` is a process-wide counter that only grows: a timing site reads it before and
after the code it times and subtracts the difference (:class:`Stopwatch`). Numba's
compilations are counted through its ``numba:compile`` events (loads from its disk cache are
not compilations); :func:`add` records other builds.
"""

from __future__ import annotations

import threading
import time

__all__ = ["Stopwatch", "add", "total"]

_LOCK = threading.Lock()
_TOTAL = [0.0]  # [s]
_LISTENING = [False]


def add(seconds: float) -> None:
    """Count ``seconds`` [s] of compilation done outside numba (e.g. a C++ build)."""
    with _LOCK:
        _TOTAL[0] += float(seconds)


def _listen() -> None:
    """Register, once per process, a listener that counts numba's outermost compilations."""
    from numba.core import event

    class _Counter(event.Listener):
        def __init__(self) -> None:
            self._depth = 0
            self._start = 0.0

        def on_start(self, ev: event.Event) -> None:
            if self._depth == 0:
                self._start = time.perf_counter()
            self._depth += 1

        def on_end(self, ev: event.Event) -> None:
            self._depth -= 1
            if self._depth == 0:
                add(time.perf_counter() - self._start)

    event.register("numba:compile", _Counter())


def total() -> float:
    """Seconds [s] this process has spent compiling so far (a non-decreasing counter)."""
    if not _LISTENING[0]:
        with _LOCK:
            if not _LISTENING[0]:
                _listen()
                _LISTENING[0] = True
    return _TOTAL[0]


class Stopwatch:
    """Wall time since creation, split into compilation and the rest.

    ``watch = Stopwatch()``; ... ; ``watch.compile_s`` and ``watch.work_s`` [s] (read at any
    time: the time so far). Compilations in other threads during the interval are counted
    too (numba compiles under one process-wide lock).
    """

    def __init__(self) -> None:
        self._compiled = total()
        #: ``time.perf_counter()`` at creation [s].
        self.start = time.perf_counter()

    @property
    def compile_s(self) -> float:
        """Compilation time since creation [s]."""
        return total() - self._compiled

    @property
    def work_s(self) -> float:
        """Wall time since creation less its compilation time [s]."""
        elapsed = time.perf_counter() - self.start
        return max(elapsed - self.compile_s, 0.0)
