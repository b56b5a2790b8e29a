"""A chaotic whipping jet's answer as a distribution (issue 24 item 1 on ps-jet): members that differ only in the
nozzle perturbation's phase at t = 0 (`jet.perturbation_phase_deg`), each run alone, at several steps
(`solver.dt_safety`); per step the ensemble's mean ± standard error of the flight time, the leading bead's
landing speed and the landed stream's dry diameter and speed. Step independence of a chaotic jet means these
means agree within their errors, not that one trajectory repeats.

    python tools/jet_ensemble.py [--scene ps-jet] [--members 8] [--only K ...] [--dt-safety 0.5 0.25 0.125]
        [--set KEY=VALUE ...] [--vary KEY=V1,V2,...] [--batch --device cuda:0 --kick mean|plain]
        [-o out.jsonl] [--table JSONL ...]

``--only`` runs members K (0-based) of the ``--members`` phases 0, 360/N, … (to split an ensemble over
processes, one core each); ``--batch`` runs a step's members as one :class:`JetBatch` on ``--device`` (a GPU's
way: each jet of a batch takes the steps it takes alone, so the rows are the same jets); ``--table`` only prints
the summary of files already written. ``--vary`` makes the members the values of another key instead of the
phase (an axisymmetric jet, e.g. jetspin-pvp, is the same jet at every phase, turned). ``--kick plain`` (with
``--batch``): each frame's first kick spans the frame's own step, as before 2026-12-25 (``JetBatch.mean_kick``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig, jet_summary  # noqa: E402

KEYS = ("flight_time_ms", "deposition_velocity_m_s", "fiber_diameter_dry_median_um", "deposition_velocity_median_m_s")
#: every key of a member's row (run_member, run_batch)
ROW_KEYS = KEYS + ("n_landed", "n_stream", "stream_mass_ratio", "stream_flux_ratio", "steps", "fragment_fraction",
                   "envelope_diameter_cm",
                   # with jet.probe_height_mm > 0: the free stream above the collector, each bead weighted by its fluid
                   "probe_diameter_dry_um", "probe_diameter_dry_median_um", "probe_speed_m_s", "probe_speed_median_m_s",
                   "probe_mass_ratio", "probe_stream_crossings", "n_inserted")


PHASE = "jet.perturbation_phase_deg"


def _member(key: str, value: float) -> dict:
    """A member's row head: its phase (the default), or the value of the ``--vary`` key (paired on in ``table``)."""
    return {"phase_deg": value} if key == PHASE else {"vary": key, "member": value}


def run_member(scene, value: float, dt_safety: float, key: str = PHASE) -> dict:
    """One member alone (``key`` = ``value``: its phase, or the ``--vary`` key's value) at ``dt_safety``."""
    row = _member(key, value) | {"dt_safety": dt_safety}
    t0 = time.perf_counter()
    try:
        res = wf.run(scene.with_overrides({key: value, "solver.dt_safety": dt_safety}), device="cpu")
        s = res.summary
        row.update({k: s.get(k) for k in ROW_KEYS})
    except wf.WarpfiberError as e:
        row["error"] = str(e)[:300]
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def run_batch(scene, phases: list[float], dt_safety: float, device: str, stiffness_hold: bool = True,
              key: str = PHASE, mean_kick: bool = True) -> list[dict]:
    """The members of one step as one batch on ``device``: one row each, as :func:`run_member` writes them
    (``wall_s``: the batch's wall time over its members; ``frames``: the batch's, each one host sync).
    ``stiffness_hold`` False: the step checked against the stiffness only at each frame's start (the reference of
    tools/gpu_jet_hold.py); ``mean_kick`` False: the plain kick (``JetBatch.mean_kick``)."""
    cfgs = [JetConfig.from_scene(scene.with_overrides({key: p, "solver.dt_safety": dt_safety})) for p in phases]
    t0 = time.perf_counter()
    b = JetBatch(cfgs, device, fail_fast=False)
    b.stiffness_hold, b.mean_kick = stiffness_hold, mean_kick
    frames = [0]
    b.run(lambda _: frames.__setitem__(0, frames[0] + 1))  # (frames after which a jet still ran)
    wall = (time.perf_counter() - t0) / len(phases)
    rows = []
    for j, (p, c) in enumerate(zip(phases, cfgs)):
        row, lg = _member(key, p) | {"dt_safety": dt_safety}, b.logs[j]
        if lg.error or lg.first_land is None:
            row["error"] = (lg.error or "did not land")[:300]
        else:
            s = jet_summary(c, lg, int(b.n[j]))
            row.update({k: s.get(k) for k in ROW_KEYS})
        row.update({"wall_s": round(wall, 2), "device": device, "batch": len(phases), "frames": frames[0],
                    "stiffness_hold": stiffness_hold, "kick": "mean" if mean_kick else "plain"})
        rows.append(row)
    return rows


#: printed by ``table`` beside KEYS where every member's row has them (the probe plane's; older files lack n_inserted)
TABLE_EXTRA = ("probe_diameter_dry_um", "probe_speed_m_s", "n_inserted")


def table(rows: list[dict]) -> None:
    levels = sorted({r["dt_safety"] for r in rows}, reverse=True)
    ok_rows = [r for r in rows if "error" not in r]
    keys = KEYS + tuple(k for k in TABLE_EXTRA if ok_rows and all(r.get(k) is not None for r in ok_rows))
    print(f"{'dt_safety':>9} {'n':>3} {'failed':>6} " + " ".join(f"{k:>34}" for k in keys))
    for lv in levels:
        rr = [r for r in rows if r["dt_safety"] == lv]
        ok = [r for r in rr if "error" not in r]
        cells = []
        for k in keys:
            v = np.array([r[k] for r in ok if r.get(k) is not None], dtype=float)
            if len(v) >= 2:
                cells.append(f"{v.mean():>14.4g} ± {v.std(ddof=1) / math.sqrt(len(v)):<8.2g} (sd {v.std(ddof=1):.2g})")
            else:
                cells.append(f"{'n/a':>34}")
        print(f"{lv:>9g} {len(ok):>3} {len(rr) - len(ok):>6} " + " ".join(f"{c:>34}" for c in cells))
    # paired by member (its phase or --vary value): the step's effect member by member, against the smallest step
    ref_lv = min(levels)
    def who(r):
        return r.get("member", r.get("phase_deg"))

    ref = {who(r): r for r in rows if r["dt_safety"] == ref_lv and "error" not in r}
    for lv in levels:
        if lv == ref_lv:
            continue
        pairs = [(r, ref[who(r)]) for r in rows if r["dt_safety"] == lv and "error" not in r and who(r) in ref]
        for k in keys:
            d = np.array([r[k] / q[k] - 1 for r, q in pairs if r.get(k) is not None and q.get(k)])
            if len(d) >= 2:
                print(f"{k} at {lv:g} against {ref_lv:g}, paired by member: {100 * d.mean():+.2f} ± "
                      f"{100 * d.std(ddof=1) / math.sqrt(len(d)):.2f} % (n = {len(d)})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="ps-jet")
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--only", type=int, nargs="*")
    ap.add_argument("--dt-safety", type=float, nargs="+", default=[0.5, 0.25, 0.125])
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--batch", action="store_true", help="a step's members as one batch (the GPU's way)")
    ap.add_argument("--device", default="cpu", help="with --batch: the batch's device")
    ap.add_argument("--vary", help="KEY=V1,V2,...: the members are these values of KEY (not phases)")
    ap.add_argument("--kick", choices=("mean", "plain"), default="mean",
                    help="with --batch: the first kick of a frame whose step changed (JetBatch.mean_kick)")
    ap.add_argument("-o", "--out")
    ap.add_argument("--table", nargs="*")
    a = ap.parse_args(argv)
    if a.kick == "plain" and not a.batch:
        ap.error("--kick plain needs --batch (a member run alone takes the engine's default, the mean kick)")
    if a.table:
        table([json.loads(line) for f in a.table for line in open(f) if line.strip()])
        return 0
    base = wf.load_scene(a.scene)
    if a.set:
        base = base.with_overrides(list(a.set))
    key, values = PHASE, None
    if a.vary:
        key, _, vals = a.vary.partition("=")
        try:
            values = [float(v) for v in vals.split(",")]
        except ValueError:
            ap.error(f"--vary {a.vary!r}: expected KEY=V1,V2,... with numbers")
    members = a.only if a.only else range(len(values) if values else a.members)
    rows = []
    for lv in a.dt_safety:
        phases = [values[k] if values else 360.0 * k / a.members for k in members]
        done = (run_batch(base, phases, lv, a.device, key=key, mean_kick=a.kick == "mean") if a.batch
                else (run_member(base, p, lv, key) for p in phases))
        for r in done:
            row = dict(r, scene=a.scene, set=list(a.set))
            rows.append(row)
            print(json.dumps(row), flush=True)
            if a.out:
                with open(a.out, "a") as fh:
                    fh.write(json.dumps(row) + "\n")
    table(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
