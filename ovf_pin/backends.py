"""Where the targets of an effectiveness map are planned: in-process, a process pool, or Ray.

Every backend runs the same function, :func:`solve_targets`, on chunks of targets
(:func:`chunk_size`: up to 32, at least four per worker) with a planner that each worker builds
once from a :func:`~ovf_pin.scenario.scenario_bundle` (the scenario and URDF as text), so
workers on other machines need no shared files. OVF plans a chunk in lock step
(:mod:`ovf_pin.planners._lockstep`). Rows come back chunk by chunk in completion order; the
study writes them as they arrive.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import socket
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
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


def build_planner(
    bundle: Mapping[str, str],
    method: str,
    overrides: Mapping[str, Any],
    workdir: str | os.PathLike[str],
) -> Planner:
    """A planner for the bundled scenario; its URDF and meshes are written into ``workdir``.

    The caller owns ``workdir`` and removes it when the planner is no longer used (the robot
    may read its URDF again, e.g. for the satellite's box).
    """
    scenario = scenario_from_bundle(bundle, workdir)
    return make_planner(method, scenario, **dict(overrides))


@dataclass(frozen=True)
class _Recipe:
    """What each worker builds its planner from (:func:`build_planner`), as plain data."""

    bundle: dict[str, str]
    method: str
    overrides: dict[str, Any]

    def build(self, workdir: str | os.PathLike[str]) -> Planner:
        """The planner, its URDF and meshes written into ``workdir``."""
        return build_planner(self.bundle, self.method, self.overrides, workdir)


class _Backend:
    """A backend's entry point: the rows of a run's tasks (none for no task)."""

    def run(
        self,
        bundle: Mapping[str, str],
        method: str,
        overrides: Mapping[str, Any],
        tasks: Iterable[Task],
    ) -> Iterator[dict[str, Any]]:
        """Yield one result row per task, in completion order."""
        tasks = list(tasks)
        if tasks:
            yield from self._rows(_Recipe(dict(bundle), method, dict(overrides)), tasks)

    def _rows(self, recipe: _Recipe, tasks: list[Task]) -> Iterator[dict[str, Any]]:
        raise NotImplementedError


@contextlib.contextmanager
def _run_folder() -> Iterator[str]:
    """A temporary folder for one run's workers, removed at the end (also on Ctrl-C, errors)."""
    with tempfile.TemporaryDirectory(prefix="ovf_pin_map_", ignore_cleanup_errors=True) as top:
        yield top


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
        **result.attitude_figures(),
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


def _init_worker(recipe: _Recipe, top: str) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the run and reports it; a
    # worker would only print a KeyboardInterrupt traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    workdir = tempfile.mkdtemp(prefix="ovf_pin_worker_", dir=top)  # removed with ``top``
    _WORKER["planner"] = recipe.build(workdir)


def _work(chunk: list[Task]) -> list[dict[str, Any]]:
    return solve_targets(_WORKER["planner"], chunk)


class LocalBackend(_Backend):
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

    def _rows(self, recipe: _Recipe, tasks: list[Task]) -> Iterator[dict[str, Any]]:
        parts = chunks(tasks, chunk_size(len(tasks), self.jobs))
        with _run_folder() as top:
            if self.jobs == 1:
                planner = recipe.build(top)
                for part in parts:
                    yield from solve_targets(planner, part)
                return
            yield from self._pool(recipe, parts, top)

    def _pool(self, recipe: _Recipe, parts: list[list[Task]], top: str) -> Iterator[dict[str, Any]]:
        with ProcessPoolExecutor(
            max_workers=self.jobs, initializer=_init_worker, initargs=(recipe, top)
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
class RayBackend(_Backend):
    """A Ray cluster: ``address="auto"`` or ``"HOST:PORT"`` joins one, ``None`` starts a local one.

    Each actor builds its planner once; targets are spread over ``jobs`` actors (default: the
    cluster's CPUs). Install with ``pip install "ovf-pin[dist]"``.
    """

    name = "ray"

    def __init__(self, jobs: int | None = None, address: str | None = None):
        if jobs is not None and int(jobs) < 1:
            raise OvfPinError(f"--jobs must be at least 1 Ray actor, got {jobs}")
        self.address = check_ray_address(address)
        try:
            import ray
        except ImportError:
            raise MissingDependencyError(
                'the ray backend needs Ray: pip install "ovf-pin[dist]"'
            ) from None
        self._ray = ray
        self.jobs = None if jobs is None else int(jobs)
        if self.address not in (None, "auto"):
            probe_ray_address(self.address)

    def _rows(self, recipe: _Recipe, tasks: list[Task]) -> Iterator[dict[str, Any]]:
        ray = self._ray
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
            actors = [actor_cls.remote(recipe) for _ in range(jobs)]
            try:
                pool = ray.util.ActorPool(actors)
                parts = chunks(tasks, chunk_size(len(tasks), jobs))
                for rows in pool.map_unordered(lambda a, part: a.solve.remote(part), parts):
                    yield from rows
            finally:  # each actor removes its folder (its URDF and meshes)
                with contextlib.suppress(Exception):
                    ray.get([a.close.remote() for a in actors], timeout=30)
        finally:
            if started_here:
                ray.shutdown()


#: Seconds to wait for a TCP connection to a Ray cluster's address before giving up.
RAY_CONNECT_TIMEOUT_S = 10.0

_HOST_PORT = re.compile(
    r"^(?:ray://)?(?P<host>[A-Za-z0-9._-]+|\[[0-9A-Fa-f:.]+\]):(?P<port>\d{1,5})$"
)


def check_ray_address(address: str | None) -> str | None:
    """``address`` if it is ``None``, ``"auto"`` or ``[ray://]HOST:PORT``.

    Raises:
        OvfPinError: Another form (the message gives the valid ones).
    """
    if address is None or address == "auto":
        return address
    match = _HOST_PORT.match(str(address).strip())
    if match is None or not 0 < int(match["port"]) < 65536:
        raise OvfPinError(
            f"--address {address!r} is not a Ray cluster address; give 'auto' (the cluster "
            "this machine belongs to) or HOST:PORT (e.g. 10.0.0.5:6379, port 1-65535), or "
            "leave it out to start a local cluster"
        )
    return str(address).strip()


def probe_ray_address(address: str, timeout: float | None = None) -> None:
    """Refuse a ``HOST:PORT`` where nothing accepts connections (Ray would retry for minutes).

    Args:
        address: ``[ray://]HOST:PORT``, as :func:`check_ray_address` accepts it.
        timeout: Seconds to wait for the connection [s]; :data:`RAY_CONNECT_TIMEOUT_S` if None.

    Raises:
        OvfPinError: The host is unknown, the connection is refused or times out.
    """
    match = _HOST_PORT.match(address)
    if match is None:  # pragma: no cover - check_ray_address came first
        raise OvfPinError(f"--address {address!r} is not HOST:PORT")
    host, port = match["host"].strip("[]"), int(match["port"])
    wait = RAY_CONNECT_TIMEOUT_S if timeout is None else timeout
    try:
        with socket.create_connection((host, port), timeout=wait):
            pass
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else str(exc)
        raise OvfPinError(
            f"no Ray cluster answers at {address} ({reason}, after at most {wait:g} s); start "
            f"one there (ray start --head --port={port}), give the address `ray status` shows, "
            "or leave --address out to start a local cluster"
        ) from None


class _RayPlanner:
    """A Ray actor holding one planner."""

    def __init__(self, recipe: _Recipe):
        self._workdir = tempfile.mkdtemp(prefix="ovf_pin_worker_")  # on the actor's machine
        self._planner = recipe.build(self._workdir)

    def solve(self, chunk: list[Task]) -> list[dict[str, Any]]:
        return solve_targets(self._planner, chunk)

    def close(self) -> None:
        """Remove the actor's folder (the URDF and meshes)."""
        shutil.rmtree(self._workdir, ignore_errors=True)


#: Backends by CLI name.
BACKENDS = {"local": LocalBackend, "ray": RayBackend}


def make_backend(name: str, jobs: int | None = None, address: str | None = None) -> Any:
    """The backend ``name`` ("local" or "ray")."""
    if name == "local":
        if address is not None:
            raise OvfPinError("--address applies to the ray backend only")
        return LocalBackend(jobs)
    if name == "ray":
        return RayBackend(jobs, address)  # checks jobs and address before importing Ray
    raise OvfPinError(f"unknown backend {name!r}; use one of {', '.join(BACKENDS)}")
