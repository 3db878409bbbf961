"""Effectiveness maps: plan to every target of a grid and measure δ (Rybus 2022, eq. 34).

δ = |Π_S| / (|Π_T| - |Π_Γ|): Π_T the targets of the grid, Π_Γ those inside an obstacle, Π_S
those the planner solves. The paper says only "inside obstacles". Its planners avoid the
obstacles enlarged by the safe zone, and a target in a safe zone cannot be reached without a
link touching the enlarged obstacle (planners report it as ``target_in_obstacle``), so the
primary figure ``delta`` takes Π_Γ as the targets inside the *enlarged* obstacles;
``delta_real`` takes the real ones (it counts safe-zone targets as failures).

A study writes into one directory:
    ``manifest.json``  what is being computed: hashes of the scenario text, the URDF text, the
                       mesh files and the SRDF, the method, options, grid and versions, and
                       ``study_sha256``, one hash of all of them (``--resume`` refuses a study
                       whose inputs changed and says which),
    ``results.csv``    one row per target, each with the study's id (``study``: 16 hex digits
                       of ``study_sha256``, so a missing or rebuilt manifest cannot adopt
                       another study's rows), appended and flushed as results arrive, so a killed
                       run loses at most the targets in flight; ``resume=True`` finishes it
                       without recomputing finished targets; sorted by index at the end,
    ``summary.json``   δ, counts per status, timings, machine and versions,
    ``map.png``        the map in the style of Fig. 12 (needs the ``viz`` extra),
    ``tree.npz``       (RRT) the tree, reused on resume,
    ``.lock``          an advisory lock held while a run writes here: a second writer is
                       refused.

Every file but ``results.csv`` is written atomically (temporary file, fsync, rename), so it
is either the old version or the new one. ``results.csv`` is appended and fsynced row by row;
on resume, rows that do not parse or do not match the grid (a damaged disk block, a hand edit)
are reported and recomputed.

For RRT one tree per scenario answers every target, as in the paper; it is grown once in this
process and queried here, whatever the backend.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import math
import os
import platform
import sys
import time
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ovf_pin import __version__
from ovf_pin._atomic import atomic_path, write_text_atomic
from ovf_pin._limits import check_option_sizes
from ovf_pin.backends import LocalBackend, solve_target
from ovf_pin.errors import MissingDependencyError, OvfPinError
from ovf_pin.planners import Status, check_scenario_options, get_planner, make_planner
from ovf_pin.scenario import Scenario, TargetGrid, scenario_bundle, urdf_mesh_files

if TYPE_CHECKING:
    from ovf_pin.planners.base import Planner

try:  # POSIX; elsewhere a study folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

__all__ = ["MAX_TARGETS", "RESULT_COLUMNS", "read_results", "run_map", "summarize"]

#: Most targets in one study. The grid, its flags and the result rows are held in memory
#: (about 1 kB per target), so a bigger grid is refused before anything is written.
MAX_TARGETS = 1_000_000

_STATUSES = frozenset(s.value for s in Status)

#: Columns of ``results.csv`` (``z`` only for spatial scenarios).
RESULT_COLUMNS = [
    "index",
    "x",
    "y",
    "status",
    "success",
    "planning_time_s",
    "steps",
    "total_steps",
    "gamma",
    "final_error_m",
    "in_obstacle",
    "in_safe_zone",
    "attitude_final_deg",
    "attitude_max_deg",
    "study",
]


def _columns(dim: int) -> list[str]:
    return RESULT_COLUMNS[:3] + (["z"] if dim == 3 else []) + RESULT_COLUMNS[3:]


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _file_sha256(path: Path | None) -> str | None:
    if path is None:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _versions() -> dict[str, str]:
    import coal
    import numba
    import pinocchio

    return {
        "ovf_pin": __version__,
        "pinocchio": pinocchio.__version__,
        "coal": getattr(coal, "__version__", "unknown"),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }


#: What each identity key of the manifest stands for, in the order a mismatch names them.
_IDENTITY = {
    "scenario_sha256": "the scenario file (robot, initial state, obstacles, target, grid)",
    "urdf_sha256": "the robot's URDF text (or the mounted arm's, and how it is mounted)",
    "meshes_sha256": "the URDF's mesh files",
    "srdf_sha256": "the SRDF",
    "method": "the method",
    "options": "the planner options",
    "grid": "the grid",
    "versions": "the versions of ovf_pin or its libraries",
}


def _manifest(
    scenario: Scenario, method: str, grid: TargetGrid, options: Mapping[str, Any]
) -> dict[str, Any]:
    """What determines a study's results, and ``study_sha256``: one hash of all of it."""
    bundle = scenario_bundle(scenario)
    robot = scenario.robot
    urdf_text = bundle.get("urdf_text")
    if urdf_text is None:  # mounted: the arm's URDF text and the mounting
        arm = _file_sha256(robot.urdf_path) or "no file"
        urdf_text = arm + "\n" + bundle.get("description", "")
    meshes = sorted(
        (ref.filename, _file_sha256(ref.path) or "not found") for ref in urdf_mesh_files(robot)
    )
    manifest: dict[str, Any] = {
        "scenario": scenario.name,
        "scenario_file": bundle["name"],
        "scenario_sha256": _sha256(bundle["scenario_text"]),
        "urdf_sha256": _sha256(urdf_text),
        "meshes_sha256": _sha256(json.dumps(meshes)),
        "srdf_sha256": _file_sha256(robot.srdf_path),
        "method": method,
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in options.items()},
        "grid": {
            "lower": grid.lower.tolist(),
            "upper": grid.upper.tolist(),
            "shape": list(grid.shape),
        },
        "versions": _versions(),
    }
    identity = {k: manifest[k] for k in _IDENTITY}
    manifest["study_sha256"] = _sha256(json.dumps(identity, sort_keys=True, default=str))
    return manifest


def _study_id(manifest: Mapping[str, Any]) -> str:
    """The study's id in every results row: the first 16 hex digits of ``study_sha256``."""
    return str(manifest["study_sha256"])[:16]


def _row_problem(row: Mapping[str, Any], points: np.ndarray | None) -> str | None:
    """Why a parsed results row is unusable, or ``None`` if it is a complete result."""
    if None in row or any(v is None for v in row.values()):
        return "wrong number of fields"
    try:
        index = int(row["index"])
        coords = [float(row[c]) for c in ("x", "y", "z") if c in row]
        time_s = float(row["planning_time_s"])
        int(row["steps"])
        int(row["total_steps"])
        if row["final_error_m"]:
            float(row["final_error_m"])
    except (KeyError, TypeError, ValueError):
        return "a field is missing or not a number"
    if row["status"] not in _STATUSES:
        return f"unknown status {row['status']!r}"
    flags = (row["success"], row["in_obstacle"], row["in_safe_zone"])
    if any(f not in ("0", "1") for f in flags) or (row["success"] == "1") != (
        row["status"] == "success"
    ):
        return "success/in_obstacle/in_safe_zone flags are not 0/1 or disagree with status"
    if not (math.isfinite(time_s) and time_s >= 0.0):
        return f"planning time {row['planning_time_s']!r}"
    if points is not None:
        if not 0 <= index < len(points):
            return f"index {index} outside the grid (0..{len(points) - 1})"
        if len(coords) != points.shape[1] or not np.allclose(
            coords, points[index], rtol=0.0, atol=1e-9
        ):
            return f"coordinates {coords} are not those of grid target {index}"
    return None


def _read_results(
    path: Path, points: np.ndarray | None = None
) -> tuple[dict[int, dict[str, str]], list[str]]:
    """Valid rows by target index, and a description of each damaged line."""
    rows: dict[int, dict[str, str]] = {}
    damaged: list[str] = []
    if not path.exists():
        return rows, damaged
    with path.open("rb") as fh:
        text = fh.read().decode("utf-8", errors="replace")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith(("\n", "\r")):
        lines = lines[:-1]  # written only in part when the run was killed
    if not lines:
        return rows, damaged
    header = next(csv.reader(lines[:1]), [])
    if "index" not in header or "status" not in header:
        raise OvfPinError(
            f"{path}: the first line is not the results header ({header[:4]}...); "
            "the file is damaged: move it away and start the study again"
        )
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue  # a blank line carries no result
        try:
            fields = next(csv.reader([line]))
        except (csv.Error, StopIteration):
            damaged.append(f"line {number}: not CSV")
            continue
        row: dict[Any, Any] = dict(zip(header, fields, strict=False))
        if len(fields) != len(header):
            row[None] = fields[len(header) :]
        problem = _row_problem(row, points)
        if problem is None:
            rows[int(row["index"])] = row
        else:
            damaged.append(f"line {number}: {problem}")
    return rows, damaged


def read_results(path: str | Path, points: np.ndarray | None = None) -> dict[int, dict[str, str]]:
    """Complete rows of a ``results.csv`` by target index.

    A torn last line (killed run) and damaged rows (missing or non-numeric fields, an unknown
    status, and with ``points`` coordinates that are not those of the grid) are skipped; a
    later row for the same index replaces an earlier one.

    Args:
        path: The file.
        points: The grid targets (size, dim) [m], to check each row's coordinates.
    """
    return _read_results(Path(path), points)[0]


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)
    return str(value)


class _ResultsWriter:
    """Appends rows to results.csv, flushed and synced so a SIGKILL loses nothing written."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = path
        self.columns = columns
        fresh = not path.exists() or path.stat().st_size == 0
        self._fh = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.writer(self._fh)
        if fresh:
            self._writer.writerow(columns)
            self._flush()

    def _flush(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def write(self, row: Mapping[str, Any]) -> None:
        self._writer.writerow([_format(row.get(c)) for c in self.columns])
        self._flush()

    def close(self) -> None:
        self._fh.close()


@contextlib.contextmanager
def _study_lock(out: Path) -> Iterator[None]:
    """Hold an advisory lock on the study folder; refuse if another process holds it."""
    if fcntl is None:  # pragma: no cover
        yield
        return
    path = out / ".lock"
    fh = path.open("a+", encoding="utf-8")
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            raise OvfPinError(
                f"{out} is in use by another ovf-pin map run (pid {holder}); wait for it to "
                "finish, or pick another --out"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        yield
    finally:
        fh.close()  # releases the lock


def _check_size(grid: TargetGrid) -> None:
    size = math.prod(grid.shape)  # exact: no overflow of a huge --grid
    if size > MAX_TARGETS:
        shape = " x ".join(str(n) for n in grid.shape)
        raise OvfPinError(
            f"the grid has {shape} = {size:,} targets, more than the {MAX_TARGETS:,} one study "
            f"holds (about 1 kB of memory each); use a smaller --grid, or split the area "
            "into several studies"
        )


def _read_manifest(path: Path) -> dict[str, Any]:
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        old, reason = None, str(exc)
    else:
        reason = "not a JSON object"
    if not isinstance(old, dict):
        raise OvfPinError(
            f"{path} is damaged ({reason}). It only records what the study computes: if "
            f"results.csv in {path.parent} came from this same command, delete {path.name} "
            "and run again with --resume (it is rebuilt, and every result row is checked "
            "against the grid and must carry this study's id); otherwise pick another --out"
        )
    return old


def _refuse_foreign_rows(
    path: Path, rows: Mapping[int, Mapping[str, str]], manifest: Mapping[str, Any]
) -> None:
    """Refuse result rows that another study wrote (their ``study`` id is not this one's).

    The id travels in every row, so a deleted or rebuilt manifest cannot make one study
    adopt and summarise another's rows.
    """
    study = _study_id(manifest)
    foreign = Counter(r.get("study") or "none" for r in rows.values() if r.get("study") != study)
    if foreign:
        ids = ", ".join(f"{k} ({n} rows)" for k, n in foreign.most_common(3))
        raise OvfPinError(
            f"{path} holds rows of another study (study id {ids}; this study is {study}): the "
            "scenario, robot, meshes, method, options, grid or versions differ, or the file "
            "was written by an ovf-pin without study ids; pick another --out"
        )


def _repair(path: Path) -> None:
    """Drop a torn last line so appended rows start on a line of their own."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        with path.open("r+b") as fh:
            fh.truncate(cut)


def _machine() -> dict[str, Any]:

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "versions": _versions(),
    }


def _attitudes(rows: list[Mapping[str, str]], key: str) -> list[float]:
    """The attitude column ``key`` [deg] of rows that have it (older studies do not)."""
    return [float(r[key]) for r in rows if r.get(key) not in (None, "")]


def summarize(
    rows: Mapping[int, Mapping[str, str]],
    grid_size: int,
    attitude_limit_deg: float | None = None,
) -> dict[str, Any]:
    """δ under both readings of Π_Γ, counts per status and the mean time of successes.

    With ``attitude_limit_deg`` [deg], also ``delta_attitude``: δ counting only the
    successes whose satellite never turned more than that from its start.
    """
    statuses = Counter(r["status"] for r in rows.values())
    solved = [r for r in rows.values() if r["status"] == "success"]
    in_real = sum(r["in_obstacle"] == "1" for r in rows.values())
    in_enlarged = sum(r["in_safe_zone"] == "1" for r in rows.values())
    times = [float(r["planning_time_s"]) for r in solved]
    free_real = grid_size - in_real
    free_enlarged = grid_size - in_enlarged
    return {
        "targets": grid_size,
        "finished": len(rows),
        "solved": len(solved),
        "inside_obstacles": in_real,
        "inside_safe_zones": in_enlarged,
        "delta": len(solved) / free_enlarged if free_enlarged else None,
        "delta_real": len(solved) / free_real if free_real else None,
        "pi_gamma": (
            "targets in the enlarged obstacles (delta); in the real ones (delta_real); "
            "and in the satellite body at its initial pose (both)"
        ),
        "delta_note": (
            None
            if free_enlarged
            else "no target of the grid lies outside the enlarged obstacles "
            "(|Π_T| - |Π_Γ| = 0); move or enlarge the grid"
        ),
        "status_counts": dict(sorted(statuses.items())),
        "mean_planning_time_success_s": float(np.mean(times)) if times else None,
        **_attitude_summary(solved, free_enlarged, attitude_limit_deg),
    }


def _attitude_summary(
    solved: list[Mapping[str, str]], free: int, limit: float | None
) -> dict[str, Any]:
    """The satellite's rotation over the successes [deg]; δ within an attitude bound."""
    final = _attitudes(solved, "attitude_final_deg")
    largest = _attitudes(solved, "attitude_max_deg")
    out: dict[str, Any] = {
        "median_attitude_final_deg_success": float(np.median(final)) if final else None,
        "max_attitude_max_deg_success": float(np.max(largest)) if largest else None,
    }
    if limit is not None:
        within = sum(a <= limit for a in largest)
        out["attitude_limit_deg"] = float(limit)
        out["delta_attitude"] = within / free if free and len(largest) == len(solved) else None
    return out


def run_map(
    scenario: Scenario,
    method: str,
    out_dir: str | Path,
    *,
    grid: TargetGrid | None = None,
    backend: Any = None,
    resume: bool = False,
    overrides: Mapping[str, Any] | None = None,
    progress: bool = True,
    plot: bool = True,
    attitude_limit_deg: float | None = None,
) -> dict[str, Any]:
    """Plan to every target of the grid, writing results as they arrive.

    Args:
        scenario: A scenario loaded from a file (workers rebuild it from its text).
        method: Planner name ("ovf", "apf", "rrt").
        out_dir: Directory for manifest, results, summary and map.
        grid: Targets; the scenario's grid if omitted.
        backend: A backend from :mod:`ovf_pin.backends`; a local pool over every core if omitted.
        resume: Continue a study in ``out_dir``; without it an existing study is an error.
        overrides: Planner option overrides.
        progress: Show progress bars (tqdm) on stderr.
        plot: Write ``map.png`` (skipped with a note when matplotlib is missing).
        attitude_limit_deg: Also report ``delta_attitude``, δ of the successes whose
            satellite turned at most this much [deg] (see :func:`summarize`).

    Returns:
        The summary dict, also written to ``summary.json``.

    Raises:
        OvfPinError: A grid-less scenario, a study directory that holds another study, or
            existing results without ``resume``; a ``[planner.*]`` table of the scenario with
            an unknown planner or option (ScenarioError naming the file and key).
    """
    start = time.perf_counter()
    grid = grid or scenario.grid
    if grid is None:
        raise OvfPinError(
            f"scenario {scenario.name!r} has no [grid]; give one in the file or --grid N"
        )
    _check_size(grid)
    overrides = dict(overrides or {})
    check_scenario_options(scenario)  # the file's [planner.*] tables, in its name
    options = (
        get_planner(method)
        .Options.from_mapping(scenario.options_for(method), **overrides)
        .to_dict()
    )
    check_option_sizes(options)
    manifest = _manifest(scenario, method, grid, options)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OvfPinError(f"{out} is a file, not a study directory; pick another --out")
    out.mkdir(parents=True, exist_ok=True)
    with _study_lock(out):
        return _run_locked(
            scenario,
            method,
            out,
            grid,
            backend,
            resume,
            overrides,
            progress,
            plot,
            manifest,
            start,
            attitude_limit_deg,
        )


def _run_locked(
    scenario: Scenario,
    method: str,
    out: Path,
    grid: TargetGrid,
    backend: Any,
    resume: bool,
    overrides: dict[str, Any],
    progress: bool,
    plot: bool,
    manifest: dict[str, Any],
    start: float,
    attitude_limit_deg: float | None = None,
) -> dict[str, Any]:
    """:func:`run_map` once the study folder is locked."""
    from tqdm.auto import tqdm

    manifest_path = out / "manifest.json"
    results_path = out / "results.csv"
    points = grid.points()
    if manifest_path.exists():
        if not resume:
            raise OvfPinError(
                f"{out} already holds a study; add --resume to finish it or pick another --out"
            )
        old = _read_manifest(manifest_path)
        if old != manifest:
            changed = [v for k, v in _IDENTITY.items() if old.get(k) != manifest[k]]
            changed = changed or [k for k in manifest if old.get(k) != manifest[k]]
            raise OvfPinError(
                f"{out} holds a different study: since it was started, {', '.join(changed)} "
                "changed, so its results would mix two set-ups; pick another --out (or "
                "restore what changed)"
            )
    else:
        if results_path.exists() and results_path.stat().st_size > 0:
            if not resume:
                raise OvfPinError(
                    f"{results_path} exists without a manifest; add --resume to finish that "
                    "study with this command (its rows are checked against the grid), or pick "
                    "another --out"
                )
            rows, damaged = _read_results(results_path, points)
            if damaged and not rows:
                raise OvfPinError(
                    f"{results_path} does not match this grid ({damaged[0]}); pick another --out"
                )
            _refuse_foreign_rows(results_path, rows, manifest)
        write_text_atomic(manifest_path, json.dumps(manifest, indent=2))

    checker = scenario.checker
    # Π_Γ (eq. 34): targets in the obstacles, and in the satellite body at its initial pose
    # (no planner may reach into it; none of the paper's grids meets it).
    body = scenario.robot.satellite_box(scenario.initial.q)
    in_body = [body is not None and body.contains(np.asarray(p)) for p in points]
    in_real = [
        b or checker.obstacle_containing(p, enlarged=False) is not None
        for p, b in zip(points, in_body, strict=True)
    ]
    in_enl = [
        b or checker.obstacle_containing(p, enlarged=True) is not None
        for p, b in zip(points, in_body, strict=True)
    ]
    _repair(results_path)
    done, damaged = _read_results(results_path, points)
    _refuse_foreign_rows(results_path, done, manifest)
    study = _study_id(manifest)
    if damaged:
        shown = "; ".join(damaged[:5]) + ("; ..." if len(damaged) > 5 else "")
        print(
            f"ovf-pin: {results_path}: {len(damaged)} damaged row(s) ignored and their targets "
            f"recomputed ({shown})",
            file=sys.stderr,
        )
    todo = [(i, tuple(float(x) for x in p)) for i, p in enumerate(points) if i not in done]
    columns = _columns(scenario.robot.dim)
    writer = _ResultsWriter(results_path, columns)
    extra: dict[str, Any] = {}
    bar = tqdm(
        total=len(points),
        initial=len(done),
        desc=f"{scenario.name} {method}",
        unit="target",
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        for row in _solve_all(scenario, method, overrides, todo, backend, out, extra, progress):
            i = row["index"]
            p = points[i]
            row.update(
                x=float(p[0]),
                y=float(p[1]),
                success=row["status"] == "success",
                in_obstacle=in_real[i],
                in_safe_zone=in_enl[i],
                study=study,
            )
            if len(p) == 3:
                row["z"] = float(p[2])
            writer.write(row)
            bar.update(1)
    finally:
        writer.close()
        bar.close()

    rows = read_results(results_path, points)
    _refuse_foreign_rows(results_path, rows, manifest)
    missing = [i for i in range(len(points)) if i not in rows]
    if missing:
        raise OvfPinError(f"{len(missing)} targets have no result (e.g. index {missing[0]})")
    _rewrite_sorted(results_path, rows, columns)
    summary = summarize(rows, len(points), attitude_limit_deg)
    summary.update(
        scenario=scenario.name,
        method=method,
        grid=list(grid.shape),
        backend=getattr(backend, "name", "local"),
        jobs=getattr(backend, "jobs", None),
        computed_this_run=len(todo),
        resumed_with=len(done),
        damaged_rows_recomputed=len(damaged),
        wall_time_s=time.perf_counter() - start,
        options=manifest["options"],
        study_sha256=manifest["study_sha256"],
        machine=_machine(),
        **extra,
    )
    summary["map_png"] = _plot(scenario, points, rows, out, method, summary) if plot else None
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False))
    return summary


def _solve_all(
    scenario: Scenario,
    method: str,
    overrides: Mapping[str, Any],
    todo: list[tuple[int, tuple[float, ...]]],
    backend: Any,
    out: Path,
    extra: dict[str, Any],
    progress: bool,
) -> Iterable[dict[str, Any]]:
    if get_planner(method).shares_a_tree:
        planner = make_planner(method, scenario, **dict(overrides))
        yield from _solve_tree(planner, todo, out, extra, progress)
        return
    backend = backend or LocalBackend()
    yield from backend.run(scenario_bundle(scenario), method, overrides, todo)


def _solve_tree(
    planner: Planner,
    todo: list[tuple[int, tuple[float, ...]]],
    out: Path,
    extra: dict[str, Any],
    progress: bool,
) -> Iterable[dict[str, Any]]:
    """The rows of a planner that shares one RRT tree over the targets (kept in ``out``)."""
    from tqdm.auto import tqdm

    from ovf_pin.planners.rrt import RRTTree

    if planner.options.goal_bias > 0.0:
        # Each target grows its own tree toward it (RRTPlanner._plan): no shared tree is
        # grown or stored, and each row's planning time includes its tree.
        extra["tree"] = "one goal-biased tree per target"
        for index, point in tqdm(todo, desc="RRT targets", disable=not progress):
            yield solve_target(planner, index, point)
        return
    tree_path = out / "tree.npz"
    tree = None
    if tree_path.exists() and todo:  # with every result present the tree is not needed
        try:
            tree = RRTTree.load(tree_path)
        except OvfPinError as exc:
            print(
                f"ovf-pin: {tree_path} is damaged ({exc}); growing the tree again (the same "
                "seed gives the same tree)",
                file=sys.stderr,
            )
    if tree is not None:
        planner.use_tree(tree)
    elif todo:
        bar = tqdm(
            total=planner.options.vertices,
            initial=1,
            desc="RRT tree",
            unit="vertex",
            disable=not progress,
            dynamic_ncols=True,
        )
        last = [1]

        def tick(count: int) -> None:
            bar.update(count - last[0])
            last[0] = count

        try:
            tree = planner.build(progress=tick)
        finally:
            bar.close()
        with atomic_path(tree_path) as tmp:
            tree.save(tmp)
    if planner.tree is not None:
        extra["tree_vertices"] = len(planner.tree)
        extra["tree_build_time_s"] = planner.tree.build_time_s
    for index, point in todo:
        row = solve_target(planner, index, point)
        yield row


def _rewrite_sorted(path: Path, rows: Mapping[int, Mapping[str, str]], columns: list[str]) -> None:
    with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for i in sorted(rows):
            writer.writerow([rows[i].get(c, "") for c in columns])


def _plot(
    scenario: Scenario,
    points: np.ndarray,
    rows: Mapping[int, Mapping[str, str]],
    out: Path,
    method: str,
    summary: Mapping[str, Any],
) -> str | None:
    try:
        from ovf_pin.viz.maps import plot_map
    except MissingDependencyError as exc:
        print(f"ovf-pin: no map.png: {exc}", file=sys.stderr)
        return None
    statuses = [rows[i]["status"] for i in range(len(points))]
    path = out / "map.png"
    delta = summary["delta"]
    plot_map(  # 3D: one panel per z
        scenario,
        points,
        statuses,
        path,
        title=f"{scenario.name}, {method.upper()}: "
        + ("δ undefined (no free target)" if delta is None else f"δ = {delta:.4f}"),
    )
    return str(path)
