"""Parameter sweeps on Dask distributed: ``wf.sweep`` and ``warpfiber sweep``.

A sweep is a base scene, the keys to vary (a full grid, or lists zipped side by side), optional
fixed overrides and a number of seeds. Every run is a validated scene, checked before anything
starts (a bad value is exit 2 naming the key, as with ``--set``), named by the hash of its full
scene text, and run as one Dask task: a ``LocalCluster`` of one-thread worker processes by default
(one per core, or one per GPU where there are GPUs), or any scheduler address (e.g. a cluster
started with dask-jobqueue on SLURM). Results go to ``DIR/runs/<id>.h5``; ``DIR/sweep.csv`` gets a
row per run (run id, seed, the varied keys, status, then the summary keys) and is rewritten
atomically as runs finish, so an interrupted sweep keeps its table. Running the same sweep again
skips every run whose result file is there (same scene text = same id), so a sweep resumes, and a
grid extended by new values runs only the new points. ``DIR/sweep.json`` records the plan.

``filter`` adds the filtration numbers of each mat (pressure drop, MPPS, efficiency and figure of merit
at chosen particle sizes and at the MPPS), ``analyze`` its pore sizes and orientation and ``flow`` the
structure-resolved permeability and pressure drop (see :func:`row_extras`), computed by the worker right after the run, and for a resumed run from its file.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .errors import BadInputError, WarpfiberError
from .scene import Scene, load_scene, parse_set, parse_sets, unique_keys

STATUS_DONE, STATUS_RESUMED, STATUS_FAILED = "done", "resumed", "failed"


def parse_vary(item: str) -> tuple[str, list]:
    """``"fibers.diameter_um=2,3,4"`` -> ("fibers.diameter_um", [2, 3, 4]). Each value is read as
    TOML (a bare word is a string); a right-hand side that is a TOML array of values
    (``domain.size_um=[[100,100],[200,200]]``) gives its items, for values that contain commas."""
    if "=" not in item:
        raise BadInputError(f'--vary expects key.path=v1,v2,..., got "{item}"', key=item)
    path, text = item.split("=", 1)
    path, text = path.strip(), text.strip()
    if text.startswith("[["):
        _, values = parse_set(f"{path}={text}")
        if not isinstance(values, list):
            raise BadInputError(f'--vary {path}: "{text}" is not a TOML array of values', key=path)
    else:
        values = [parse_set(f"{path}={v}")[1] for v in text.split(",") if v.strip()]
    if not values:
        raise BadInputError(f"--vary {path}: no values given", key=path)
    return path, values


@dataclass(frozen=True)
class Run:
    """One point of a sweep: its ``overrides`` (varied keys and seed) and validated ``scene``."""

    index: int
    overrides: dict
    scene: Scene
    run_id: str = field(default="")

    @property
    def seed(self) -> int:
        return self.scene.seed


def plan(scene: Scene, vary: Mapping[str, list], seeds: int = 1, zip_lists: bool = False,
         sets: Mapping[str, Any] | None = None) -> list[Run]:
    """The runs of a sweep, each scene validated now (errors name the key and value)."""
    if seeds < 1:
        raise BadInputError(f"--seeds must be at least 1 (got {seeds})", key="--seeds")
    if not vary:
        raise BadInputError("a sweep needs at least one --vary key.path=v1,v2,...", key="--vary")
    if sets:
        scene = scene.with_overrides(dict(sets))
    keys = list(vary)
    if zip_lists:
        lengths = {k: len(v) for k, v in vary.items()}
        if len(set(lengths.values())) != 1:
            raise BadInputError(f"--zip needs lists of one length; got {lengths}", key="--vary")
        points = list(zip(*vary.values()))
    else:
        points = list(itertools.product(*vary.values()))
    runs, seen = [], set()
    for point in points:
        for s in range(seeds):
            ov = dict(zip(keys, point))
            ov["scene.seed"] = scene.seed + s if "scene.seed" not in vary else ov["scene.seed"] + s
            try:
                sc = scene.with_overrides(ov)
            except BadInputError as e:
                raise BadInputError(f"sweep point {json.dumps(ov, default=str)}: {e}", key="--vary") from None
            rid = hashlib.sha1(sc.to_toml().encode()).hexdigest()[:12]
            if rid in seen:
                continue  # the same scene twice (repeated values): run it once
            seen.add(rid)
            runs.append(Run(len(runs), ov, sc, rid))
    return runs


def _default_workers(n_runs: int) -> int:
    from .device import init_warp

    wp = init_warp()
    n_gpu = wp.get_cuda_device_count() if wp.is_cuda_available() else 0
    return max(1, min(n_runs, n_gpu or os.cpu_count() or 1))


def check_flow(flow: Mapping | None) -> dict | None:
    """Validated ``flow`` {voxel_um, velocity_cm_s} options of a sweep."""
    if flow is None:
        return None
    bad = sorted(set(flow) - {"voxel_um", "velocity_cm_s"})
    if bad:
        raise BadInputError(f"unknown flow option {bad[0]}; allowed: velocity_cm_s, voxel_um", key="--flow")
    flow = {"voxel_um": None, "velocity_cm_s": 10.0, **flow}
    v = flow["velocity_cm_s"]
    if not (isinstance(v, (int, float)) and 0 < v <= 1e4):
        raise BadInputError(f"the face velocity must be > 0 and <= 10000 cm/s (got {v})", key="--flow-velocity-cm-s")
    return flow


def check_extras(filter: Mapping | None, analyze: Mapping | None) -> tuple[dict | None, dict | None]:
    """Validated ``filter`` {particle_nm, velocity_cm_s, pressure_drop} and ``analyze`` {voxel_um}
    options of a sweep (exit 2 naming the option before any run starts)."""
    from .filtration import PRESSURE_DROP_MODELS, parse_particles

    if filter is not None:
        allowed = {"particle_nm", "velocity_cm_s", "pressure_drop"}
        bad = sorted(set(filter) - allowed)
        if bad:
            raise BadInputError(f"unknown filter option {bad[0]}; allowed: {', '.join(sorted(allowed))}", key="--filter")
        filter = {"particle_nm": "100,300,1000", "velocity_cm_s": 10.0, "pressure_drop": "kuwabara", **filter}
        parse_particles(filter["particle_nm"])
        if filter["pressure_drop"] not in PRESSURE_DROP_MODELS + ("flow",):
            raise BadInputError(f'unknown pressure-drop model "{filter["pressure_drop"]}"; allowed: '
                                f'{", ".join(PRESSURE_DROP_MODELS)}, flow (the structure-resolved solve)',
                                key="--filter-pressure-drop")
        v = filter["velocity_cm_s"]
        if not (isinstance(v, (int, float)) and 0 < v <= 1000):
            raise BadInputError(f"the face velocity must be > 0 and <= 1000 cm/s (got {v})", key="--filter-velocity-cm-s")
    if analyze is not None:
        analyze = {"voxel_um": None, **analyze}
        bad = sorted(set(analyze) - {"voxel_um"})
        if bad:
            raise BadInputError(f"unknown analyze option {bad[0]}; allowed: voxel_um", key="--analyze")
    return filter, analyze


def row_extras(result, filter: Mapping | None, analyze: Mapping | None, device: str = "cpu",
               flow: Mapping | None = None) -> dict:
    """The columns ``filter`` and ``analyze`` add to a sweep row: ``pressure_drop_Pa``, ``mpps_nm``,
    ``efficiency_mpps``, ``figure_of_merit_mpps_per_Pa``, and per particle size D nm ``efficiency_Dnm``,
    ``figure_of_merit_Dnm_per_Pa``; the pore and orientation numbers (``analysis.analyze.sweep_columns``);
    ``flow``: ``flow_permeability_m2``, ``flow_pressure_drop_Pa`` (the structure-resolved solve), its
    voxel, steps and whether it converged.
    A result these do not apply to (a jet) gets ``extras_error`` instead."""
    from .filtration import FiltrationModel, filtration, parse_particles

    row: dict = {}
    try:
        if filter is not None:
            model = FiltrationModel(filter["pressure_drop"])
            # the MPPS over the whole default range, not only between the sizes asked for; it depends on
            # the efficiencies alone, so the search needs no pressure drop (no flow solve)
            search = FiltrationModel("kuwabara", model.diffusion_guard)
            mpps = filtration(result, filter["velocity_cm_s"], "10:5000", model=search).mpps
            sizes = parse_particles(filter["particle_nm"])
            rep = filtration(result, filter["velocity_cm_s"], [*(sizes * 1e9), mpps * 1e9], model=model)
            row["pressure_drop_Pa"] = float(rep.pressure_drop)
            row["mpps_nm"] = float(mpps * 1e9)
            row["efficiency_mpps"] = float(rep.efficiency[-1])
            row["figure_of_merit_mpps_per_Pa"] = float(rep.figure_of_merit[-1])
            for d, e, q in zip(sizes, rep.efficiency[:-1], rep.figure_of_merit[:-1]):
                tag = f"{d * 1e9:.4g}nm"
                row[f"efficiency_{tag}"] = float(e)
                row[f"figure_of_merit_{tag}_per_Pa"] = float(q)
        if analyze is not None:
            from .analysis.analyze import analyze as run_analysis, sweep_columns

            row.update(sweep_columns(run_analysis(result, voxel_um=analyze.get("voxel_um"), device=device)))
        if flow is not None:
            from .flow import flow as solve_flow

            out = solve_flow(result, voxel_um=flow.get("voxel_um"), velocity_cm_s=flow["velocity_cm_s"], device=device)
            row.update({"flow_permeability_m2": out["permeability_m2"], "flow_pressure_drop_Pa": out["pressure_drop_Pa"],
                        "flow_voxel_um": out["voxel_um"], "flow_steps": out["steps"], "flow_converged": out["converged"]})
    except WarpfiberError as e:
        row["extras_error"] = str(e)
    return row


def _run_task(jobs: list[tuple[str, str]], device: str, filter: Mapping | None = None,
              analyze: Mapping | None = None, flow: Mapping | None = None) -> list[dict]:
    """A Dask task: run each (scene TOML, result path) of ``jobs`` in turn on this worker, save
    each atomically, return their summaries (or errors). Several runs per task (``batch``) spare
    small scenes the per-task overhead; a capability with a batched engine (many jets in one launch,
    issue 7) is where the batch will go to the device at once."""
    import warpfiber as wf

    if device == "auto":
        device = _worker_device()
    out = []
    for scene_toml, out_path in jobs:
        try:
            result = wf.run(wf.Scene.from_toml(scene_toml), device=device)
            result.save(out_path)
            out.append({"status": STATUS_DONE, **result.summary, **row_extras(result, filter, analyze, device, flow)})
        except WarpfiberError as e:
            out.append({"status": STATUS_FAILED, "error": str(e)})
    return out


def _worker_device() -> str:
    """``cuda:k`` for the k-th worker of this machine (one GPU each) where there are GPUs; a worker
    that sees one GPU (CUDA_VISIBLE_DEVICES set by a job scheduler) takes it; else ``cpu``."""
    from .device import init_warp

    wp = init_warp()
    n = wp.get_cuda_device_count() if wp.is_cuda_available() else 0
    if n == 0:
        return "cpu"
    try:
        from distributed import get_worker

        name = str(get_worker().name)
        k = int(name) if name.isdigit() else int(hashlib.sha1(name.encode()).hexdigest(), 16)
    except (ImportError, ValueError):
        k = 0
    return f"cuda:{k % n}"


class SweepResult:
    """The table of a sweep: ``rows`` (list of dicts, one per run, in plan order), ``columns``,
    ``to_pandas()``, ``csv_path``; ``n_failed``, ``n_resumed``."""

    def __init__(self, rows: list[dict], columns: list[str], csv_path: Path):
        self.rows, self.columns, self.csv_path = rows, columns, csv_path

    def __len__(self):
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    @property
    def n_failed(self) -> int:
        return sum(r.get("status") == STATUS_FAILED for r in self.rows)

    @property
    def n_resumed(self) -> int:
        return sum(r.get("status") == STATUS_RESUMED for r in self.rows)

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.columns)


def _csv_text(rows: list[dict], lead: list[str]) -> tuple[str, list[str]]:
    cols = list(lead)
    for r in rows:
        cols.extend(k for k in r if k not in cols)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (json.dumps(v) if isinstance(v, (list, dict)) else v) for k, v in r.items()})
    return buf.getvalue(), cols


def sweep(scene: Scene | str, vary: Mapping[str, list] | list[str], out: str | os.PathLike | None = None, *,
          seeds: int = 1, sets: Mapping[str, Any] | list[str] | None = None, zip_lists: bool = False,
          scheduler: str = "local", n_workers: int | None = None, device: str = "auto", batch: int = 1,
          progress: bool = False, filter: Mapping | None = None, analyze: Mapping | None = None,
          flow: Mapping | None = None) -> SweepResult:
    """Run a parameter sweep (see the module docstring); returns its :class:`SweepResult`.

    Args:
        scene: base scene (a :class:`Scene`, path or bundled name).
        vary: ``{"fibers.diameter_um": [2, 3, 4], ...}`` or ``["fibers.diameter_um=2,3,4", ...]``.
        out: the sweep folder (created; default ``<scene name>-sweep``); resumed when it holds
            results of the same runs.
        seeds: seeds per point (the scene's seed, +1, ...).
        sets: fixed overrides for every run, like ``--set``.
        zip_lists: pair the lists element by element instead of taking their grid.
        scheduler: ``local`` (a LocalCluster on this machine) or a Dask scheduler address.
        n_workers: local workers (default: one per GPU, else one per core; at most one per run).
        device: ``auto`` (a GPU per worker where there are GPUs) | ``cpu`` | ``cuda:N``.
        batch: runs per Dask task (default 1); more for many small scenes.
        filter: add filtration columns: ``{}`` for the defaults, or any of ``particle_nm`` (sizes whose
            efficiency and figure of merit get columns, default "100,300,1000"), ``velocity_cm_s`` (10),
            ``pressure_drop`` ("kuwabara"); see :func:`row_extras`.
        analyze: add pore and orientation columns: ``{}``, or ``{"voxel_um": X}``.
        flow: add the structure-resolved permeability and pressure drop: ``{}``, or any of ``voxel_um``,
            ``velocity_cm_s``.
    """
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise BadInputError("sweeps need Dask distributed: pip install 'warpfiber[sweep]'") from None
    from .safety import hold_outputs

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    if isinstance(vary, (list, tuple)):
        vary = unique_keys((parse_vary(v) for v in vary), "--vary",
                           "list all the values of a key in one --vary key.path=v1,v2,...")
    if isinstance(sets, (list, tuple)):
        sets = parse_sets(sets)
    both = sorted(set(vary) & set(sets or {}))
    if both:
        raise BadInputError("given both as --vary and as --set; keep one", key=both[0])
    runs = plan(scene, vary, seeds, zip_lists, sets)
    filter, analyze = check_extras(filter, analyze)
    flow = check_flow(flow)
    if out is None:
        out = f"{scene.name}-sweep"
    if not (isinstance(batch, int) and 1 <= batch <= 100_000):
        raise BadInputError(f"--batch must be an integer from 1 to 100000 (got {batch})", key="--batch")
    if n_workers is not None and not (isinstance(n_workers, int) and 1 <= n_workers <= 4096):
        raise BadInputError(f"--workers must be an integer from 1 to 4096 (got {n_workers})", key="--workers")
    if device != "auto":  # a bad device fails here, before any folder exists, not in every worker
        from .device import resolve_device

        resolve_device(device)
    out = Path(out)  # checked by its lock (a folder whose parent can be written), before anything is made
    created = not out.exists()
    try:
        with hold_outputs([out], folders=True):
            return _sweep_in(out, scene, vary, runs, seeds, sets, zip_lists, scheduler, n_workers, device,
                             batch, progress, filter, analyze, flow)
    except BaseException:
        # a sweep that failed before any run leaves no folder behind
        if created and out.is_dir() and not any((out / "runs").glob("*.h5")):
            import shutil

            shutil.rmtree(out, ignore_errors=True)
        raise


def _sweep_in(out: Path, scene, vary, runs, seeds, sets, zip_lists, scheduler, n_workers, device, batch,
              progress, filter=None, analyze=None, flow=None) -> "SweepResult":
    """The body of :func:`sweep` once its plan is valid and its folder is locked."""
    from distributed import Client, LocalCluster, as_completed

    from .progress import Progress
    from .results import atomic_write_text, load_result
    from .safety import clean_stale_temps_in

    client = cluster = None
    if scheduler != "local":  # reach the scheduler before writing anything
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as e:
            raise BadInputError(f"cannot reach the Dask scheduler at {scheduler}: {e}", key="--scheduler") from None
    (out / "runs").mkdir(parents=True, exist_ok=True)
    clean_stale_temps_in(out)  # left by a sweep (or its workers) that was killed
    clean_stale_temps_in(out / "runs")
    keys = list(vary)
    atomic_write_text(out / "sweep.json", json.dumps({
        "scene": scene.to_toml(), "vary": vary, "zip": zip_lists, "seeds": seeds, "sets": sets or {},
        "runs": [{"run": r.run_id, "seed": r.seed, "overrides": r.overrides} for r in runs]},
        indent=1, default=str))

    rows: dict[int, dict] = {}
    lead = ["run", "seed", *[k for k in keys if k != "scene.seed"], "status"]

    def row_of(run: Run, summary: dict) -> dict:
        return {"run": run.run_id, "seed": run.seed, **{k: run.overrides[k] for k in keys if k != "scene.seed"},
                **summary}

    def write_csv() -> list[str]:
        text, columns = _csv_text([rows[i] for i in sorted(rows)], lead)
        atomic_write_text(out / "sweep.csv", text)
        return columns

    todo = []
    for run in runs:
        path = out / "runs" / f"{run.run_id}.h5"
        if path.is_file():
            try:
                res = load_result(path, arrays=any(x is not None for x in (filter, analyze, flow)))
                if res.scene.to_toml() == run.scene.to_toml():
                    extras = row_extras(res, filter, analyze, "cpu" if device == "auto" else device, flow)
                    rows[run.index] = row_of(run, {"status": STATUS_RESUMED, **res.summary, **extras})
                    continue
            except WarpfiberError:
                pass  # unreadable: run it again
        todo.append(run)
    cols = write_csv()
    t0 = time.perf_counter()
    if todo:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=n_workers or _default_workers(len(todo)), threads_per_worker=1,
                                   processes=True, dashboard_address=None)
            client = Client(cluster)
        futures = {}
        try:
            for i in range(0, len(todo), batch):
                group = todo[i:i + batch]
                jobs = [(r.scene.to_toml(), str(out / "runs" / f"{r.run_id}.h5")) for r in group]
                f = client.submit(_run_task, jobs, device, filter, analyze, flow, key=f"warpfiber-{group[0].run_id}-{len(group)}", pure=False)
                futures[f] = group
            with Progress(len(todo), "run", enabled=progress, desc="sweep") as bar:
                for f in as_completed(futures):
                    group = futures[f]
                    try:
                        summaries = f.result()
                    except Exception as e:  # a crash inside the task (a lost worker), not a warpfiber error
                        summaries = [{"status": STATUS_FAILED, "error": f"{type(e).__name__}: {e}"}] * len(group)
                    for run, summary in zip(group, summaries):
                        rows[run.index] = row_of(run, summary)
                    cols = write_csv()
                    bar.update(len(group))
        finally:
            for f in futures:
                f.cancel()
            client.close()
            if cluster is not None:
                cluster.close()
    elif client is not None:
        client.close()
    res = SweepResult([rows[i] for i in sorted(rows)], cols, out / "sweep.csv")
    res.wall_s = time.perf_counter() - t0
    return res
