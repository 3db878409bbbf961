"""Where the targets of an effectiveness map are planned: in-process, a process pool, or Ray.

Every backend runs the same function, :func:`solve_target`, on a planner that each worker
builds once from a :func:`~ovf_pin.scenario.scenario_bundle` (the scenario and URDF as text),
so workers on other machines need no shared files. Results come back in completion order;
the study writes them as they arrive.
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

__all__ = ["BACKENDS", "LocalBackend", "RayBackend", "make_backend", "solve_target"]

#: A task: (target index, x, y[, z]).
Task = tuple[int, tuple[float, ...]]


def build_planner(bundle: Mapping[str, str], method: str, overrides: Mapping[str, Any]) -> Planner:
    """A planner for the bundled scenario (the URDF is written to a private temp dir)."""
    workdir = tempfile.mkdtemp(prefix="ovf_pin_worker_")
    scenario = scenario_from_bundle(bundle, workdir)
    return make_planner(method, scenario, **dict(overrides))


def solve_target(planner: Planner, index: int, point: tuple[float, ...]) -> dict[str, Any]:
    """Plan to one target and return its result row (no trajectory arrays)."""
    result = planner.plan(np.array(point, dtype=float))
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


# ---------------------------------------------------------------------- local
_WORKER: dict[str, Planner] = {}


def _init_worker(bundle: Mapping[str, str], method: str, overrides: Mapping[str, Any]) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the run and reports it; a
    # worker would only print a KeyboardInterrupt traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER["planner"] = build_planner(bundle, method, overrides)


def _work(task: Task) -> dict[str, Any]:
    index, point = task
    return solve_target(_WORKER["planner"], index, point)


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
        if self.jobs == 1:
            planner = build_planner(bundle, method, overrides)
            for index, point in tasks:
                yield solve_target(planner, index, point)
            return
        with ProcessPoolExecutor(
            max_workers=self.jobs,
            initializer=_init_worker,
            initargs=(dict(bundle), method, dict(overrides)),
        ) as pool:
            # Keep a bounded window in flight so a killed run loses little and memory stays flat.
            pending: set[Future] = set()
            it = iter(tasks)
            window = 4 * self.jobs
            try:
                for task in it:
                    pending.add(pool.submit(_work, task))
                    if len(pending) >= window:
                        break
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        yield fut.result()
                    for task in it:
                        pending.add(pool.submit(_work, task))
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
            yield from pool.map_unordered(lambda a, t: a.solve.remote(*t), tasks)
        finally:
            if started_here:
                ray.shutdown()


class _RayPlanner:
    """A Ray actor holding one planner."""

    def __init__(self, bundle: Mapping[str, str], method: str, overrides: Mapping[str, Any]):
        self._planner = build_planner(bundle, method, overrides)

    def solve(self, index: int, point: tuple[float, ...]) -> dict[str, Any]:
        return solve_target(self._planner, index, point)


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
