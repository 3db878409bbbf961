"""Where the targets of an effectiveness map are planned: in-process, a process pool, or Ray.

Every backend runs the same function, :func:`solve_targets`, on chunks of targets
(:func:`chunk_size`: up to 32, at least four per worker) with a planner that each worker builds
once from a :func:`~ovf_pin.scenario.scenario_bundle` (the scenario and URDF as text), so
workers on other machines need no shared files. OVF plans a chunk in lock step
(:mod:`ovf_pin.planners._lockstep`). Rows come back chunk by chunk in completion order; the
study writes them as they arrive.
"""

from __future__ import annotations

import os
import signal
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

import numpy as np

from ovf_pin.errors import MissingDependencyError, OvfPinError
from ovf_pin.planners import make_planner
from ovf_pin.planners.base import Planner
from ovf_pin.scenario import scenario_from_bundle

__all__ = [
    "BACKENDS",
    "LocalBackend",
    "RayBackend",
    "chunk_size",
    "make_backend",
    "solve_target",
    "solve_targets",
]

#: A task: (target index, x, y[, z]).
Task = tuple[int, tuple[float, ...]]


def build_planner(bundle: Mapping[str, str], method: str, overrides: Mapping[str, Any]) -> Planner:
    """A planner for the bundled scenario (the URDF is written to a private temp dir)."""
    workdir = tempfile.mkdtemp(prefix="ovf_pin_worker_")
    scenario = scenario_from_bundle(bundle, workdir)
    return make_planner(method, scenario, **dict(overrides))


def _row(index: int, result: Any) -> dict[str, Any]:
    """A result row (no trajectory arrays) of one planned target."""
    final_error = None
    if result.trajectory is not None:
        final_error = float(np.linalg.norm(result.trajectory.ee[-1] - result.target))
    gamma = result.extras.get("gamma")
    return {
        "index": int(index),
        "status": result.status.value,
        "planning_time_s": float(result.planning_time_s),
        "steps": int(result.steps),
        "total_steps": int(result.extras.get("total_steps", result.steps)),
        "gamma": None if gamma is None else " ".join(str(int(g)) for g in gamma),
        "final_error_m": final_error,
    }


def solve_target(planner: Planner, index: int, point: tuple[float, ...]) -> dict[str, Any]:
    """Plan to one target and return its result row (no trajectory arrays)."""
    return _row(index, planner.plan(np.array(point, dtype=float)))


def solve_targets(planner: Planner, tasks: list[Task]) -> list[dict[str, Any]]:
    """Plan a chunk of targets and return their rows, in the order of ``tasks``.

    A planner with ``plan_many`` (OVF: :mod:`ovf_pin.planners._lockstep`) advances the chunk
    in lock step; the others plan one target after the other.
    """
    plan_many = getattr(planner, "plan_many", None)
    if plan_many is None:
        return [solve_target(planner, index, point) for index, point in tasks]
    results = plan_many([np.array(point, dtype=float) for _, point in tasks])
    return [_row(index, r) for (index, _), r in zip(tasks, results, strict=True)]


def chunk_size(n_tasks: int, jobs: int) -> int:
    """Targets per chunk: lock-step batches of up to 32, at least 4 chunks per worker.

    Small enough that every worker stays busy to the end and a killed run loses little,
    large enough for the lock-step loop (``plan_many``) to pay off.
    """
    return max(1, min(32, n_tasks // (4 * max(1, jobs))))


def chunks(tasks: list[Task], size: int) -> list[list[Task]]:
    """``tasks`` cut into consecutive lists of at most ``size``."""
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


# ---------------------------------------------------------------------- local
_WORKER: dict[str, Planner] = {}


def _init_worker(bundle: Mapping[str, str], method: str, overrides: Mapping[str, Any]) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the run and reports it; a
    # worker would only print a KeyboardInterrupt traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER["planner"] = build_planner(bundle, method, overrides)


def _work(chunk: list[Task]) -> list[dict[str, Any]]:
    return solve_targets(_WORKER["planner"], chunk)


class LocalBackend:
    """A process pool over the local cores (``jobs`` workers; 1 runs in this process).

    Args:
        jobs: Number of worker processes; ``None`` for every core.
    """

    name = "local"

    def __init__(self, jobs: int | None = None):
        jobs = (os.cpu_count() or 1) if jobs is None else int(jobs)
        if jobs < 1:
            raise OvfPinError(f"--jobs must be at least 1, got {jobs}")
        limit = max(64, 8 * (os.cpu_count() or 1))  # a typo must not fork thousands of processes
        if jobs > limit:
            raise OvfPinError(
                f"--jobs {jobs} is more than {limit} worker processes ({os.cpu_count()} CPUs "
                "here); use at most the number of CPUs, or the ray backend for a cluster"
            )
        self.jobs = jobs

    def run(
        self,
        bundle: Mapping[str, str],
        method: str,
        overrides: Mapping[str, Any],
        tasks: Iterable[Task],
    ) -> Iterator[dict[str, Any]]:
        """Yield one result row per task, in completion order."""
        tasks = list(tasks)
        if not tasks:
            return
        parts = chunks(tasks, chunk_size(len(tasks), self.jobs))
        if self.jobs == 1:
            planner = build_planner(bundle, method, overrides)
            for part in parts:
                yield from solve_targets(planner, part)
            return
        with ProcessPoolExecutor(
            max_workers=self.jobs,
            initializer=_init_worker,
            initargs=(dict(bundle), method, dict(overrides)),
        ) as pool:
            # Keep a bounded window in flight so a killed run loses little and memory stays flat.
            pending: set[Future] = set()
            it = iter(parts)
            window = 2 * self.jobs
            try:
                for part in it:
                    pending.add(pool.submit(_work, part))
                    if len(pending) >= window:
                        break
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        yield from fut.result()
                    for part in it:
                        pending.add(pool.submit(_work, part))
                        if len(pending) >= window:
                            break
            except BaseException:  # Ctrl-C, or the consumer stopped: drop queued targets
                pool.shutdown(wait=True, cancel_futures=True)
                raise


# ---------------------------------------------------------------------- ray
class RayBackend:
    """A Ray cluster: ``address="auto"`` or ``"HOST:PORT"`` joins one, ``None`` starts a local one.

    Each actor builds its planner once; targets are spread over ``jobs`` actors (default: the
    cluster's CPUs). Install with ``pip install "ovf-pin[dist]"``.
    """

    name = "ray"

    def __init__(self, jobs: int | None = None, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise MissingDependencyError(
                'the ray backend needs Ray: pip install "ovf-pin[dist]"'
            ) from None
        self._ray = ray
        self.address = address
        self.jobs = jobs

    def run(
        self,
        bundle: Mapping[str, str],
        method: str,
        overrides: Mapping[str, Any],
        tasks: Iterable[Task],
    ) -> Iterator[dict[str, Any]]:
        """Yield one result row per task, in completion order."""
        ray = self._ray
        tasks = list(tasks)
        if not tasks:
            return
        started_here = not ray.is_initialized()
        if started_here:
            kwargs: dict[str, Any] = {"ignore_reinit_error": True, "log_to_driver": False}
            if self.address:
                kwargs["address"] = self.address
            elif self.jobs:
                kwargs["num_cpus"] = self.jobs
            ray.init(**kwargs)
        try:
            jobs = self.jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))
            actor_cls = ray.remote(num_cpus=1)(_RayPlanner)
            actors = [actor_cls.remote(dict(bundle), method, dict(overrides)) for _ in range(jobs)]
            pool = ray.util.ActorPool(actors)
            parts = chunks(tasks, chunk_size(len(tasks), jobs))
            for rows in pool.map_unordered(lambda a, part: a.solve.remote(part), parts):
                yield from rows
        finally:
            if started_here:
                ray.shutdown()


class _RayPlanner:
    """A Ray actor holding one planner."""

    def __init__(self, bundle: Mapping[str, str], method: str, overrides: Mapping[str, Any]):
        self._planner = build_planner(bundle, method, overrides)

    def solve(self, chunk: list[Task]) -> list[dict[str, Any]]:
        return solve_targets(self._planner, chunk)


#: Backends by CLI name.
BACKENDS = {"local": LocalBackend, "ray": RayBackend}


def make_backend(name: str, jobs: int | None = None, address: str | None = None) -> Any:
    """The backend ``name`` ("local" or "ray")."""
    if name == "local":
        if address is not None:
            raise OvfPinError("--address applies to the ray backend only")
        return LocalBackend(jobs)
    if name == "ray":
        return RayBackend(jobs, address)
    raise OvfPinError(f"unknown backend {name!r}; use one of {', '.join(BACKENDS)}")
