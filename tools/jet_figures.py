"""Figs. 2.12, 3.10 (fibre diameter, landing speed, flight time vs voltage and distance) and 2.8a
(diameter vs concentration) of the dissertation, with its stated values beside ours.

    python tools/jet_figures.py [fig2.12 fig3.10 fig2.8a] [--level 100:4000] [--device cpu]
        [--out docs/data/jet_figures.json] [--plot DIR]

Every point of a figure is one jet of a single :class:`JetBatch` (one launch integrates them all:
the GPU path of a sweep). A level ``I:S`` is jet.insert_length_um = I, jet.max_segment_um = S.
The dissertation gives these figures as plots; its text states the changes quoted in CLAIMS.
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig, jet_summary  # noqa: E402

FIGS = {
    "fig2.12": ("ps-jet", [("jet.voltage_kV", v) for v in (10.0, 15.0, 20.0, 25.0)]
                + [("jet.distance_cm", h) for h in (5.0, 10.0, 15.0)]),
    "fig3.10": ("pcl-jet", [("jet.voltage_kV", v) for v in (10.0, 15.0, 20.0, 25.0)]
                + [("jet.distance_cm", h) for h in (5.0, 10.0, 15.0)]),
    "fig2.8a": ("ps-jet", [("jet.concentration_wt", c) for c in (0.20, 0.25, 0.30)]),
}

CLAIMS = {  # the dissertation's text (section 2.4 and 3.4)
    "fig2.12": "10 -> 25 kV: diameter +250 %, landing speed +30 %, flight time shorter; 5 -> 15 cm: diameter "
               "-300 % (i.e. /4), speed -25 %; at 11 kV, 10 cm: ~110 -> ~4 µm, ~20 m/s, envelope 6-7 cm, ~5 ms",
    "fig3.10": "10 -> 25 kV: diameter +250 %, speed +100 %; longer distance: thinner fibres; at 14 kV, 15 cm: "
               "~70 -> ~1 µm",
    "fig2.8a": "20 -> 30 wt %: diameter ~2 -> ~6 µm (simulated and measured)",
}


def run_figure(name, level, device):
    scene_name, points = FIGS[name]
    ins, seg = (float(v) for v in level.split(":"))
    base = wf.load_scene(scene_name).with_overrides({"jet.insert_length_um": ins, "jet.max_segment_um": seg})
    cfgs = [JetConfig.from_scene(base.with_overrides({k: v})) for k, v in points]
    t0 = time.perf_counter()
    b = JetBatch(cfgs, device)
    b.run()
    wall = time.perf_counter() - t0
    rows = []
    for (k, v), c, lg, n in zip(points, cfgs, b.logs, b.n):
        s = jet_summary(c, lg, int(n))
        rows.append({"key": k, "value": v, **{q: s[q] for q in ("fiber_diameter_um", "deposition_velocity_m_s",
                                                                 "flight_time_ms", "envelope_diameter_cm",
                                                                 "n_beads_max", "steps")}})
    return {"figure": name, "scene": scene_name, "level": level, "device": device, "wall_s": wall,
            "jets_per_launch": len(cfgs), "claim": CLAIMS[name], "rows": rows}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("figures", nargs="*", default=list(FIGS))
    ap.add_argument("--level", default="100:4000")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="docs/data/jet_figures.json")
    ap.add_argument("--plot", default="")
    a = ap.parse_args()
    out = []
    for name in a.figures:
        r = run_figure(name, a.level, a.device)
        out.append(r)
        print(f"\n{name} ({r['scene']}, level {a.level}, {r['jets_per_launch']} jets in one batch, "
              f"{r['wall_s']:.1f} s on {a.device})\n  dissertation: {r['claim']}")
        print(f"  {'key':>20} {'value':>7} {'d_f µm':>9} {'v m/s':>9} {'t ms':>8} {'env cm':>8} {'beads':>6}")
        for row in r["rows"]:
            print(f"  {row['key']:>20} {row['value']:>7g} {row['fiber_diameter_um']:>9.3g} "
                  f"{row['deposition_velocity_m_s']:>9.4g} {row['flight_time_ms']:>8.3g} "
                  f"{row['envelope_diameter_cm']:>8.3g} {row['n_beads_max']:>6d}")
    Path(a.out).write_text(json.dumps(out, indent=1))
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        Path(a.plot).mkdir(parents=True, exist_ok=True)
        for r in out:
            keys = sorted({row["key"] for row in r["rows"]})
            fig, axes = plt.subplots(len(keys), 3, figsize=(11, 3.2 * len(keys)), squeeze=False)
            for ax_row, k in zip(axes, keys):
                pts = [row for row in r["rows"] if row["key"] == k]
                for ax, q in zip(ax_row, ("fiber_diameter_um", "deposition_velocity_m_s", "flight_time_ms")):
                    ax.plot([p["value"] for p in pts], [p[q] for p in pts], "o-")
                    ax.set_xlabel(k)
                    ax.set_ylabel(q)
            fig.suptitle(f"{r['figure']} ({r['scene']})")
            fig.tight_layout()
            fig.savefig(Path(a.plot) / f"{r['figure']}.png", dpi=110)


if __name__ == "__main__":
    main()
