"""Effectiveness maps: plan to every target of a grid and measure δ (Rybus 2022, eq. 34).

δ = |Π_S| / (|Π_T| - |Π_Γ|): Π_T the targets of the grid, Π_Γ those inside an obstacle, Π_S
those the planner solves. The paper says only "inside obstacles". Its planners avoid the
obstacles enlarged by the safe zone, and a target in a safe zone cannot be reached without a
link touching the enlarged obstacle (planners report it as ``target_in_obstacle``), so the
primary figure ``delta`` takes Π_Γ as the targets inside the *enlarged* obstacles;
``delta_real`` takes the real ones (it counts safe-zone targets as failures).

A study writes into one directory:
    ``manifest.json``  what is being computed (scenario text hash, method, options, grid),
    ``results.csv``    one row per target, appended and flushed as results arrive, so a killed
                       run loses at most the targets in flight; ``resume=True`` finishes it
                       without recomputing finished targets; sorted by index at the end,
    ``summary.json``   δ, counts per status, timings, machine and versions,
    ``map.png``        the map in the style of Fig. 12 (needs the ``viz`` extra),
    ``tree.npz``       (RRT) the tree, reused on resume.

For RRT one tree per scenario answers every target, as in the paper; it is grown once in this
process and queried here, whatever the backend.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import platform
import sys
import time
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin import __version__
from ovf_pin.backends import LocalBackend, solve_target
from ovf_pin.errors import MissingDependencyError, OvfPinError
from ovf_pin.planners import get_planner, make_planner
from ovf_pin.scenario import Scenario, TargetGrid, scenario_bundle

__all__ = ["RESULT_COLUMNS", "read_results", "run_map", "summarize"]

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
]


def _columns(dim: int) -> list[str]:
    return RESULT_COLUMNS[:3] + (["z"] if dim == 3 else []) + RESULT_COLUMNS[3:]


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _manifest(
    scenario: Scenario, method: str, grid: TargetGrid, options: Mapping[str, Any]
) -> dict[str, Any]:
    bundle = scenario_bundle(scenario)
    return {
        "scenario": scenario.name,
        "scenario_file": bundle["name"],
        "scenario_sha256": _sha256(bundle["scenario_text"]),
        "urdf_sha256": _sha256(bundle["urdf_text"]),
        "method": method,
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in options.items()},
        "grid": {
            "lower": grid.lower.tolist(),
            "upper": grid.upper.tolist(),
            "shape": list(grid.shape),
        },
    }


def read_results(path: str | Path) -> dict[int, dict[str, str]]:
    """Rows of a ``results.csv`` by target index; a torn last line (killed run) is skipped."""
    path = Path(path)
    rows: dict[int, dict[str, str]] = {}
    if not path.exists():
        return rows
    with path.open(newline="", encoding="utf-8") as fh:
        text = fh.read()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # written only in part when the run was killed
    reader = csv.DictReader(lines)
    for row in reader:
        try:
            rows[int(row["index"])] = row
        except (KeyError, TypeError, ValueError):
            continue
    return rows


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
    import coal
    import pinocchio

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "versions": {
            "ovf_pin": __version__,
            "pinocchio": pinocchio.__version__,
            "coal": getattr(coal, "__version__", "unknown"),
            "numpy": np.__version__,
        },
    }


def summarize(rows: Mapping[int, Mapping[str, str]], grid_size: int) -> dict[str, Any]:
    """δ under both readings of Π_Γ, counts per status and the mean time of successes."""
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
        "pi_gamma": "targets in the enlarged obstacles (delta); in the real ones (delta_real)",
        "status_counts": dict(sorted(statuses.items())),
        "mean_planning_time_success_s": float(np.mean(times)) if times else None,
    }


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

    Returns:
        The summary dict, also written to ``summary.json``.

    Raises:
        OvfPinError: A grid-less scenario, a study directory that holds another study, or
            existing results without ``resume``.
    """
    from tqdm.auto import tqdm

    start = time.perf_counter()
    grid = grid or scenario.grid
    if grid is None:
        raise OvfPinError(
            f"scenario {scenario.name!r} has no [grid]; give one in the file or --grid N"
        )
    overrides = dict(overrides or {})
    options = (
        get_planner(method)
        .Options.from_mapping(scenario.options_for(method), **overrides)
        .to_dict()
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest = _manifest(scenario, method, grid, options)
    manifest_path = out / "manifest.json"
    results_path = out / "results.csv"
    if manifest_path.exists():
        if not resume:
            raise OvfPinError(
                f"{out} already holds a study; add --resume to finish it or pick another --out"
            )
        old = json.loads(manifest_path.read_text(encoding="utf-8"))
        if old != manifest:
            changed = sorted(k for k in manifest if old.get(k) != manifest[k])
            raise OvfPinError(
                f"{out} holds a different study (differs in {', '.join(changed)}); "
                "pick another --out"
            )
    else:
        if results_path.exists():
            raise OvfPinError(f"{results_path} exists without a manifest; pick another --out")
        manifest_path.write_text(json.dumps(manifest, indent=2), encoding="utf-8")

    points = grid.points()
    checker = scenario.checker
    in_real = [checker.obstacle_containing(p, enlarged=False) is not None for p in points]
    in_enl = [checker.obstacle_containing(p, enlarged=True) is not None for p in points]
    _repair(results_path)
    done = read_results(results_path)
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
            )
            if len(p) == 3:
                row["z"] = float(p[2])
            writer.write(row)
            bar.update(1)
    finally:
        writer.close()
        bar.close()

    rows = read_results(results_path)
    missing = [i for i in range(len(points)) if i not in rows]
    if missing:
        raise OvfPinError(f"{len(missing)} targets have no result (e.g. index {missing[0]})")
    _rewrite_sorted(results_path, rows, columns)
    summary = summarize(rows, len(points))
    summary.update(
        scenario=scenario.name,
        method=method,
        grid=list(grid.shape),
        backend=getattr(backend, "name", "local"),
        jobs=getattr(backend, "jobs", None),
        computed_this_run=len(todo),
        resumed_with=len(done),
        wall_time_s=time.perf_counter() - start,
        options=manifest["options"],
        machine=_machine(),
        **extra,
    )
    summary["map_png"] = _plot(scenario, points, rows, out, method, summary) if plot else None
    (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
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
    if method == "rrt":
        yield from _solve_rrt(scenario, overrides, todo, out, extra, progress)
        return
    backend = backend or LocalBackend()
    yield from backend.run(scenario_bundle(scenario), method, overrides, todo)


def _solve_rrt(
    scenario: Scenario,
    overrides: Mapping[str, Any],
    todo: list[tuple[int, tuple[float, ...]]],
    out: Path,
    extra: dict[str, Any],
    progress: bool,
) -> Iterable[dict[str, Any]]:
    from tqdm.auto import tqdm

    from ovf_pin.planners.rrt import RRTTree

    planner = make_planner("rrt", scenario, **dict(overrides))
    tree_path = out / "tree.npz"
    if tree_path.exists():
        planner.use_tree(RRTTree.load(tree_path))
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
        tree.save(tree_path)
    if planner.tree is not None:
        extra["tree_vertices"] = len(planner.tree)
        extra["tree_build_time_s"] = planner.tree.build_time_s
    for index, point in todo:
        row = solve_target(planner, index, point)
        yield row


def _rewrite_sorted(path: Path, rows: Mapping[int, Mapping[str, str]], columns: list[str]) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for i in sorted(rows):
            writer.writerow([rows[i].get(c, "") for c in columns])
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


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
    plot_map(
        scenario,
        points,
        statuses,
        path,
        title=f"{scenario.name}, {method.upper()}: δ = {summary['delta']:.4f}",
    )
    return str(path)
