"""Figs. 2.12, 3.10 (fibre diameter, landing speed, flight time vs voltage and distance) and 2.8a
(diameter vs concentration) of the dissertation, with its stated values beside ours.

    python tools/jet_figures.py [fig2.12 fig3.10 fig2.8a] [--level 100:8000] [--device cpu]
        [--set KEY=VALUE ...] [--out docs/data/jet_figures.json] [--plot DIR]

The figures run by default on the cone jets (docs/jet.md, "A jet that converges"): ps-cone-jet and
pcl-cone-jet; ``--scene ps-jet`` / ``--scene pcl-jet`` runs them on the dissertation's scenes at the charge
of its landing speeds (docs/jet.md, "The charge a jet can carry"). Every point of a figure is one jet of a single :class:`JetBatch` (one launch integrates them
all: the GPU path of a sweep); a jet that fails stops with its error and the others go on. A level
``I:S`` is jet.insert_length_um = I, jet.max_segment_um = S.

Per point: the leading bead's flight time and landing speed (converged under refinement), and the
medians over the landed stream (``jet.collect_ms``): wet diameter, dry diameter (the polymer once the
solvent has left, what lies in the mat) and speed. The dissertation gives these figures as plots; its
text states the changes quoted in ``CLAIMS`` and the anchor values in ``STATED``, printed beside ours.
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig, jet_summary  # noqa: E402

VOLTS = (10.0, 15.0, 20.0, 25.0)
FIGS = {  # figure: (scene, the points as (key, value), the sweep's ends for the stated ratios)
    "fig2.12": ("ps-cone-jet", [("jet.voltage_kV", v) for v in (10.0, 11.0) + VOLTS[1:]]
                + [("jet.distance_cm", h) for h in (5.0, 15.0)]),
    "fig3.10": ("pcl-cone-jet", [("jet.voltage_kV", v) for v in VOLTS[:1] + (14.0,) + VOLTS[1:]]
                + [("jet.distance_cm", h) for h in (5.0, 10.0)]),
    "fig2.8a": ("ps-cone-jet", [("jet.concentration_wt", c) for c in (0.20, 0.25, 0.30)]),
}

CLAIMS = {  # the dissertation's text (sections 2.4 and 3.4)
    "fig2.12": "10 -> 25 kV: diameter +250 %, landing speed +30 %, flight time shorter; 5 -> 15 cm: diameter "
               "/4, speed -25 %; at 11 kV, 10 cm: ~110 -> ~4 µm, ~20 m/s, envelope 6-7 cm, ~5 ms",
    "fig3.10": "10 -> 25 kV: diameter +250 %, speed +100 %; longer distance: thinner fibres; at 14 kV, 15 cm: "
               "~70 -> ~1 µm",
    "fig2.8a": "20 -> 30 wt %: diameter ~2 -> ~6 µm (simulated and measured)",
}

# ratios the text states, as (key, low, high, quantity, dissertation's high/low)
STATED = {
    "fig2.12": [("jet.voltage_kV", 10.0, 25.0, "d", 3.5), ("jet.voltage_kV", 10.0, 25.0, "v", 1.3),
                ("jet.distance_cm", 5.0, 15.0, "d", 0.25), ("jet.distance_cm", 5.0, 15.0, "v", 0.75)],
    "fig3.10": [("jet.voltage_kV", 10.0, 25.0, "d", 3.5), ("jet.voltage_kV", 10.0, 25.0, "v", 2.0)],
    "fig2.8a": [("jet.concentration_wt", 0.20, 0.30, "d", 3.0)],
}
# the base point of each scene (its own keys): the dissertation's stated values there
BASE = {"fig2.12": {"d": 4.0, "v": 20.0, "t": 5.0}, "fig3.10": {"d": 1.0}, "fig2.8a": {}}
QUANT = {"d": "fiber_diameter_dry_median_um", "v": "deposition_velocity_median_m_s", "t": "flight_time_ms"}
KEYS = ("flight_time_ms", "deposition_velocity_m_s", "fiber_diameter_median_um", "fiber_diameter_dry_median_um",
        "deposition_velocity_median_m_s", "polymer_fraction_median", "n_landed", "n_beads_max", "steps",
        "fragment_fraction", "feed_ratio", "stream_flux_radius_um", "stream_start_ms", "n_stream", "stream_mass_ratio",
        # with jet.probe_height_mm > 0 (the cone jets): the free stream above the collector, weighted by fluid
        "probe_diameter_dry_um", "probe_speed_m_s", "probe_mass_ratio")


def run_figure(name, level, device, sets=(), scene=None):
    scene_name, points = FIGS[name]
    scene_name = scene or scene_name
    ins, seg = (float(v) for v in level.split(":"))
    base = wf.load_scene(scene_name).with_overrides({"jet.insert_length_um": ins, "jet.max_segment_um": seg})
    if sets:
        base = base.with_overrides(list(sets))  # values read as TOML, like the CLI's --set
    points = [(None, None)] + points  # the scene itself first
    cfgs = [JetConfig.from_scene(base if k is None else base.with_overrides({k: v})) for k, v in points]
    t0 = time.perf_counter()
    b = JetBatch(cfgs, device, fail_fast=False)
    b.run()
    wall = time.perf_counter() - t0
    rows = []
    for (k, v), c, lg, n in zip(points, cfgs, b.logs, b.n):
        row = {"key": k or "base", "value": v, "error": lg.error}
        if not lg.error:
            s = jet_summary(c, lg, int(n))
            row.update({q: s.get(q) for q in KEYS})
            # the fluid the jet took off the nozzle (the pump's Q, or what the field drew), mL/h
            row["drawn_flow_mL_h"] = s["feed_ratio"] * c.flow_rate * 3.6e9
        rows.append(row)
    base_vals = {"jet.voltage_kV": base["jet"]["voltage_kV"], "jet.distance_cm": base["jet"]["distance_cm"],
                 "jet.concentration_wt": base["jet"]["concentration_wt"]}
    return {"figure": name, "scene": scene_name, "level": level, "set": list(sets), "device": device, "wall_s": wall,
            "jets_per_launch": len(cfgs), "claim": CLAIMS[name], "base": base_vals,
            "stated_at_base": BASE[name], "ratios": ratios(name, rows, base_vals), "rows": rows,
            "jet": dict(base["jet"])}  # the base point's jet keys as run


def _value(rows, base_vals, key, x, q):
    """Quantity q at key = x: the row that sets it, or the base point where x is the scene's own."""
    for r in rows:
        if (r["key"] == key and r["value"] == x) or (r["key"] == "base" and base_vals[key] == x):
            return None if r["error"] else r[QUANT[q]]
    return None


def ratios(name, rows, base_vals):
    out = []
    for key, lo, hi, q, theirs in STATED[name]:
        a, b = _value(rows, base_vals, key, lo, q), _value(rows, base_vals, key, hi, q)
        out.append({"key": key, "from": lo, "to": hi, "quantity": QUANT[q], "dissertation": theirs,
                    "ours": (b / a) if a and b else None})
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("figures", nargs="*", default=list(FIGS))
    ap.add_argument("--level", default="100:8000")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--out", default="docs/data/jet_figures.json")
    ap.add_argument("--plot", default="")
    ap.add_argument("--scene", default=None, help="run the figure on this scene instead (e.g. ps-jet, pcl-jet)")
    ap.add_argument("--feeds", default="", help="comma-separated jet.feed values (pump,drawn): each figure once per "
                    "feed, to compare the trend each feed gives (docs/jet.md, 'Pumped and drawn feeds')")
    a = ap.parse_args()
    out = []
    runs = [(name, feed) for name in a.figures for feed in (a.feeds.split(",") if a.feeds else [None])]
    for name, feed in runs:
        sets = list(a.set) + ([f'jet.feed="{feed}"'] if feed else [])
        r = run_figure(name, a.level, a.device, sets, a.scene)
        out.append(r)
        Path(a.out).write_text(json.dumps(out, indent=1))  # what is done so far survives a stop
        print(f"\n{name} ({r['scene']}{', feed ' + feed if feed else ''}, level {a.level}, {r['jets_per_launch']} "
              f"jets in one batch, {r['wall_s']:.1f} s on {a.device})\n  dissertation: {r['claim']}")
        print(f"  {'key':>20} {'value':>6} {'t ms':>7} {'v_lead':>7} {'d wet':>7} {'d dry':>7} {'v m/s':>7} "
              f"{'c_p':>5} {'landed':>6} {'Q mL/h':>7}")
        for row in r["rows"]:
            head = f"  {row['key']:>20} {row['value'] if row['value'] is not None else '':>6}"
            if row["error"]:
                print(f"{head}  failed: {row['error'][:90]}")
                continue
            f = lambda k, w, p: f"{row[k]:>{w}.{p}f}" if row.get(k) is not None else f"{'—':>{w}}"  # noqa: E731
            print(f"{head} {f('flight_time_ms', 7, 3)} {f('deposition_velocity_m_s', 7, 2)} "
                  f"{f('fiber_diameter_median_um', 7, 3)} {f('fiber_diameter_dry_median_um', 7, 3)} "
                  f"{f('deposition_velocity_median_m_s', 7, 2)} {f('polymer_fraction_median', 5, 2)} "
                  f"{row['n_landed']:>6d} {f('drawn_flow_mL_h', 7, 2)}")
        for q in r["ratios"]:
            ours = f"{q['ours']:.3g}" if q["ours"] else "—"
            print(f"  {q['quantity']} {q['key']} {q['from']:g} -> {q['to']:g}: x{ours} (dissertation x{q['dissertation']:g})")
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        Path(a.plot).mkdir(parents=True, exist_ok=True)
        for r in out:
            keys = [k for k in dict.fromkeys(row["key"] for row in r["rows"]) if k != "base"]
            fig, axes = plt.subplots(len(keys), 3, figsize=(11, 3.2 * len(keys)), squeeze=False)
            for ax_row, k in zip(axes, keys):
                pts = sorted([(row["value"], row) for row in r["rows"] if row["key"] == k and not row["error"]]
                             + [(r["base"][k], row) for row in r["rows"] if row["key"] == "base" and not row["error"]],
                             key=lambda p: p[0])
                for ax, q in zip(ax_row, ("fiber_diameter_dry_median_um", "deposition_velocity_median_m_s",
                                          "flight_time_ms")):
                    ax.plot([p[0] for p in pts], [p[1][q] for p in pts], "o-")
                    ax.set_xlabel(k)
                    ax.set_ylabel(q)
            fig.suptitle(f"{r['figure']} ({r['scene']}, level {r['level']})")
            fig.tight_layout()
            fig.savefig(Path(a.plot) / f"{r['figure']}.png", dpi=110)


if __name__ == "__main__":
    main()
