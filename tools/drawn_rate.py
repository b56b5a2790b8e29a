"""What sets a drawn feed's rate (issue 24 item 5: why the top's rate is so insensitive to the voltage): a jet
scene (default jetspin-pvp, JETSPIN's drawn feed and top closure; any other is run with jet.feed = "drawn") with
one input scaled at a time, the steady rate Q the jet draws off the nozzle, its exponent in each input, and the
two forces on the newest bead at the top.

    python tools/drawn_rate.py [--scene jetspin-pvp] [--inputs voltage charge viscosity ...] [--scales 0.5 1 2]
        [--t-end 12] [--window 4 12] [--set KEY=VALUE ...] [-o out.jsonl]

Q is the slope of the fluid drawn off the nozzle against time over ``--window`` (ms; a least-squares line
through every frame's count, so the start-up column and its first release are left out). The exponent of an
input is d ln Q / d ln x from the smallest to the largest scale. Beside it, the forces on a bead 2 Δ below the
nozzle (where JETSPIN's closure releases the new bead; :func:`top_forces`): the push of the nozzle's charge and
the field's pull (V₀/H, or with jet.needle_radius_um the hyperboloidal needle's field there); their ratio says
how much of the bead's start the applied voltage sets (docs/jet.md, "What sets the drawn rate").

One CPU core; each point one jet (1-7 s to 3-6 ms, a minute or two to 20 ms). Prints a table and writes one JSON
line a point.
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
from warpfiber.jet import JetBatch, JetConfig  # noqa: E402
from warpfiber.jet.config import EPS0  # noqa: E402
INPUTS = {  # name: scene key (the base value is the scene's)
    "voltage": "jet.voltage_kV",
    "charge": "jet.charge_density_C_L",
    "viscosity": "jet.viscosity_Pa_s",
    "surface_tension": "jet.surface_tension_N_m",
    "nozzle_radius": "jet.nozzle_radius_um",
    "distance": "jet.distance_cm",
    "relaxation": "jet.relaxation_time_ms",
    "density": "jet.density_kg_m3",
}


def top_forces(cfg: JetConfig) -> dict:
    """N: the nozzle's push on a bead of charge q = ρ_q π a₀² Δ at 2 Δ below it (JETSPIN's closure releases the
    new bead there; the nozzle carries q with it, half of it with this project's free top; R + a₀ with the
    linear regularisation, R with the quadratic one, to first order) and the field's pull on it."""
    q = cfg.charge_density * math.pi * cfg.nozzle_radius**2 * cfg.insert_length
    q_noz = q if cfg.top_closure == "jetspin" else 0.5 * q
    r = 2 * cfg.insert_length + (cfg.nozzle_radius if cfg.coulomb_softening_form == "linear" else 0.0)
    push = q * q_noz / (4 * math.pi * EPS0 * r**2)
    pull = q * cfg.voltage / cfg.distance
    if cfg.needle_radius > 0:
        # the hyperboloidal needle's field on its axis (kernels/jet.py needle_field): with the foci at ±a,
        # a = √(H (H + R)), η = z/a on the axis, φ = V₀ artanh η / artanh(H/a), |E| = V₀ / (a (1 − η²) artanh(H/a))
        a_f = math.sqrt(cfg.distance * (cfg.distance + cfg.needle_radius))
        eta = (cfg.distance - 2 * cfg.insert_length) / a_f
        pull = q * cfg.voltage / (a_f * (1 - eta * eta) * math.atanh(cfg.distance / a_f))
    return {"bead_charge_C": q, "nozzle_push_N": push, "field_pull_N": pull, "push_over_pull": push / pull}


def drawn_rate(scene, t_end: float, window: tuple[float, float]) -> dict:
    """The steady drawn rate (m³/s) of ``scene`` over ``window`` (s) from a run to ``t_end`` (s)."""
    cfg = JetConfig.from_scene(scene)
    rec = []

    class Fed:
        def before_host(self, b, ended):
            pass

        def after_host(self, b, ended):
            rec.append((float(b.t[0]), b.logs[0].fed_volume))

    b = JetBatch([cfg], "cpu")
    b.observers.append(Fed())
    t0 = time.perf_counter()
    lg = b.run_until(t_end)[0]
    wall = time.perf_counter() - t0
    t, v = np.array(rec).T
    m = (t >= window[0]) & (t <= window[1])
    if m.sum() < 3:
        raise ValueError(f"fewer than 3 frames in the window {window} s (the run ended at {t[-1]:.4g} s)")
    slope, _ = np.polyfit(t[m], v[m], 1)
    out = {"Q_m3_s": float(slope), "Q_mL_h": float(slope * 1e6 * 3600), "inserted": int(lg.inserted),
           "frames_in_window": int(m.sum()), "simulated_ms": 1e3 * float(t[-1]), "wall_s": round(wall, 1),
           "error": lg.error}
    if lg.first_land is not None:
        out["first_arrival_ms"] = 1e3 * lg.first_land["t"]
        # the stream: beads landed from 2 ms after the first on (medians; the leading bead's start left out)
        lt = np.array(lg.landed_t)
        k = lt >= lg.first_land["t"] + 2e-3
        if k.sum() >= 5:
            out["stream_n"] = int(k.sum())
            out["stream_diameter_um"] = 2e6 * float(np.median(np.array(lg.landed_a)[k]))
            out["stream_speed_m_s"] = float(np.median(np.linalg.norm(np.array(lg.landed_v)[k], axis=1)))
    out.update(top_forces(cfg))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="jetspin-pvp", help="a jet scene with a drawn feed (jet.feed = \"drawn\" is set)")
    ap.add_argument("--scales", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--inputs", nargs="+", default=["voltage", "charge", "viscosity"], choices=sorted(INPUTS))
    ap.add_argument("--t-end", type=float, default=12.0, help="ms")
    ap.add_argument("--window", type=float, nargs=2, default=[4.0, 12.0], help="ms")
    ap.add_argument("--set", nargs="*", default=[], help="scene overrides (TOML values, as the CLI's --set)")
    ap.add_argument("-o", "--out")
    a = ap.parse_args(argv)
    # this study scales the charge past the scene's bound on purpose: warn, do not refuse
    # (collect_ms: every point runs to t_end, whenever its first bead lands)
    base = wf.load_scene(a.scene).with_overrides({"jet.charge_check": "warn", "jet.collect_ms": a.t_end,
                                                  "jet.feed": "drawn"})
    if a.set:
        base = base.with_overrides(list(a.set))
    window = (1e-3 * a.window[0], 1e-3 * a.window[1])
    rows = []
    for name in a.inputs:
        key = INPUTS[name]
        v0 = base.get(key)
        for s in a.scales:
            if s == 1.0 and name != a.inputs[0]:
                ref = next(r for r in rows if r["scale"] == 1.0)  # the base point, run once
                rows.append(dict(ref, input=name, key=key, value=v0))
                continue
            row = {"scene": a.scene, "input": name, "key": key, "scale": s, "value": v0 * s, "set": list(a.set),
                   "t_end_ms": a.t_end, "window_ms": list(a.window)}
            try:
                row.update(drawn_rate(base.with_overrides({key: v0 * s}), 1e-3 * a.t_end, window))
            except (wf.WarpfiberError, ValueError) as e:
                row["error"] = str(e)[:300]
            rows.append(row)
            print(json.dumps(row), flush=True)
            if a.out:
                with open(a.out, "a") as fh:
                    fh.write(json.dumps(row) + "\n")
    nan = float("nan")
    print(f"\n{'input':>16} {'scale':>6} {'Q mL/h':>9} {'push/pull':>10} {'inserted':>9} {'stream d um':>12} "
          f"{'stream v':>9}")
    for r in rows:
        print(f"{r['input']:>16} {r['scale']:>6g} {r.get('Q_mL_h', nan):>9.3f} {r.get('push_over_pull', nan):>10.3g} "
              f"{r.get('inserted', 0):>9d} {r.get('stream_diameter_um', nan):>12.3f} {r.get('stream_speed_m_s', nan):>9.2f}")
    print("\nexponent d ln Q / d ln x (smallest to largest scale):")
    for name in a.inputs:
        rr = sorted((r for r in rows if r["input"] == name and r.get("Q_m3_s", 0) > 0), key=lambda r: r["scale"])
        if len(rr) >= 2:
            e = math.log(rr[-1]["Q_m3_s"] / rr[0]["Q_m3_s"]) / math.log(rr[-1]["scale"] / rr[0]["scale"])
            print(f"  {name}: {e:+.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
