"""Reproduce the dissertation's structure and filtration figures, next to its numbers.

    python tools/figures.py fig2.11c [--size-um 1000] [--jobs 4]   # PS: τ, porosity vs d_f (4 g/m²)
    python tools/figures.py fig3.9c  [--size-um 1000]              # curly PCL: τ, porosity vs d_f
    python tools/figures.py fig4.6a  [--size-um 1000]              # spacers: τ, SVF vs d_s and W_s
    python tools/figures.py fig4.7   [--size-um 1000]              # spacers: efficiency, FOM vs W_s (d_s 40 µm)
    python tools/figures.py fig4.8   [--size-um 1000]              # spacers: τ, SVF vs d_s (5 µm fibres, W_t 8, 16)
    python tools/figures.py fig5     [--size-um 400]               # dust: SVF, τ vs shape, AR, legs (6 µm)
    python tools/figures.py fig5.9   [--size-um 400]               # dust: SVF, τ vs mass diameter
    python tools/figures.py dust-size                              # dust: SVF vs domain size (finite-size check)

Every point is one mat (``--seeds`` seeds each) built from a bundled scene with overrides; points run
in parallel processes (``--jobs``) and each finished point is appended to ``--out`` (JSON lines)
at once. The table printed at the end puts the dissertation's values beside ours where its text
gives them (it gives few numbers; the figures' curves are not in the text). Full size (1 mm²) is
the dissertation's domain and takes hours on a CPU; ``--size-um`` makes quick, noisier versions.
"""

import argparse
import json
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpfiber.mat.calibration import tau_experimental  # noqa: E402

# what the dissertation's text states for each figure: {point label: {key: value}}
REFERENCE = {
    # Fig. 2.11: 78.4 µm, 94.7 % porous; set against our caliper (the calibration's thickness)
    "fig2.11c": {"d_f=3": {"thickness_caliper_um": 78.4, "porosity_caliper": 0.947}},
    "fig3.9c": {"d_f=0.8": {"thickness_um": 28.8, "porosity": 0.93}},
    "fig4.6a": {"d_s=20,W_s=1": {"dimensionless_thickness": 19.4, "svf": 0.051},
                "d_s=40,W_s=1": {"dimensionless_thickness": 21.9, "svf": 0.045}},
    "fig4.7": {}, "fig4.8": {},
    # Figs. 5.4-5.5: 6 µm spheres, 40 g/m²
    "fig5": {"brick AR2": {"svf": 0.1355, "thickness_um": 292.0}, "dandelion AR4 L3": {"svf": 0.0611, "thickness_um": 652.0}},
    "fig5.9": {}, "dust-size": {},
}


def points(fig, calibration="calibrated"):
    """(label, bundled scene, overrides) of each point of a figure; ``calibration``: the bundled PS
    table of fig2.11c's κ_s ("calibrated": the 1 mm² table; "calibrated-33df": 33 d_f domains)."""
    if fig == "fig2.11c":  # the diameters the bundled PS calibration covers
        from warpfiber.mat.calibration import load_table

        ds = sorted({p["d_um"] for p in load_table(calibration)})
        grid = [d for d in (2.0, 3.0, 4.0, 5.0, 6.0) if ds and ds[0] <= d <= ds[-1]]
        return [(f"d_f={d:g}", "ps-mat", {"fibers.diameter_um": d, "fibers.spring_N_m_kg": calibration})
                for d in grid]
    if fig == "fig3.9c":
        return [(f"d_f={d:g}", "pcl-curly-mat", {"fibers.diameter_um": d}) for d in (0.4, 0.6, 0.8, 1.0, 1.2)]
    if fig == "fig4.6a":
        return [("d_s=0,W_s=0", "spacer-mat", {"spacers.basis_weight_gsm": 0.0, "fibers.basis_weight_gsm": 8.0})] + [
            (f"d_s={ds:g},W_s={ws:g}", "spacer-mat",
             {"spacers.diameter_um": ds, "spacers.basis_weight_gsm": ws, "fibers.basis_weight_gsm": 8.0 - ws})
            for ds in (10.0, 20.0, 30.0, 40.0) for ws in (1.0, 2.0)]
    if fig == "fig4.7":  # (a) efficiency at d_s 20 and 40 µm, (b) FOM at d_s 40 µm and W_s 0-4 g/m²; W_t = 8
        return [(f"d_s=40,W_s={ws:g}", "spacer-mat",
                 {"spacers.diameter_um": 40.0, "spacers.basis_weight_gsm": ws, "fibers.basis_weight_gsm": 8.0 - ws})
                for ws in (0.0, 1.0, 2.0, 3.0, 4.0)] + [
            (f"d_s=20,W_s={ws:g}", "spacer-mat", {"spacers.diameter_um": 20.0, "spacers.basis_weight_gsm": ws,
                                                  "fibers.basis_weight_gsm": 8.0 - ws}) for ws in (1.0, 2.0)]
    if fig == "fig4.8":  # τ, SVF vs d_s for 5 µm fibres, W_t = 16 (a) and 8 g/m² (b), W_s = W_t / 4 (Fig. 4.9's text)
        return [(f"W_t={wt:g},d_s={ds:g}", "spacer-mat",
                 {"fibers.diameter_um": 5.0, "spacers.diameter_um": ds, "spacers.basis_weight_gsm": wt / 4,
                  "fibers.basis_weight_gsm": 0.75 * wt}) for wt in (8.0, 16.0) for ds in (10.0, 20.0, 30.0, 40.0)] + [
            (f"W_t={wt:g},fibres only", "spacer-mat", {"fibers.diameter_um": 5.0, "spacers.basis_weight_gsm": 0.0,
                                                        "fibers.basis_weight_gsm": wt}) for wt in (8.0, 16.0)]
    if fig == "fig5":
        pts = [("sphere", "dust-brick", {"dust.shape": "sphere"})]
        for ar in (2, 3, 4):
            pts.append((f"spherocylinder AR{ar}", "dust-spherocylinder", {"dust.aspect_ratio": float(ar)}))
            pts.append((f"brick AR{ar}", "dust-brick", {"dust.aspect_ratio": float(ar)}))
            for legs in (2, 3):
                pts.append((f"dandelion AR{ar} L{legs}", "dust-dandelion", {"dust.aspect_ratio": float(ar), "dust.legs": legs}))
        return pts
    if fig == "fig5.9":
        return [(f"{shape} d_p={d:g}", f"dust-{shape}", {"dust.mass_diameter_um": d})
                for shape in ("spherocylinder", "brick", "dandelion") for d in (3.0, 6.0, 9.0)]
    if fig == "dust-size":
        return [(f"brick L={L:g}", "dust-brick", {"domain.size_um": [L, L]}) for L in (100.0, 200.0, 400.0, 800.0)]
    raise SystemExit(f"unknown figure {fig!r}; one of {', '.join(REFERENCE)}")


def run_point(label, scene, overrides, size, seed, device, extra=()):
    import warpfiber as wf
    from warpfiber.scene import parse_set

    t0 = time.perf_counter()
    sc = wf.load_scene(scene).with_overrides({"domain.size_um": [size, size], **overrides, "scene.seed": seed,
                                              **dict(parse_set(e) for e in extra)})
    res = wf.run(sc, device=device)
    s = res.summary
    row = {"label": label, "seed": seed, "size_um": sc["domain"]["size_um"][0], "overrides": overrides,
           "set": list(extra), "integrator": s.get("integrator"), "steps": s.get("steps"),
           **{k: s.get(k) for k in ("thickness_um", "thickness_caliper_um", "svf", "svf_fibers", "svf_bulk",
                                    "porosity", "dimensionless_thickness", "basis_weight_gsm", "n_fibers",
                                    "n_spacers", "n_particles", "max_overlap_frac", "n_unsettled", "spring_N_m_kg",
                                    "fibers_in_flight", "engine_s")}}
    if scene == "ps-mat":
        row["tau_eq_2_15"] = tau_experimental(overrides["fibers.diameter_um"])
        # the calibration's measure: τ over the caliper thickness, and the porosity over that volume
        row["tau_caliper"] = s["dimensionless_thickness"] * s["thickness_caliper_um"] / s["thickness_um"]
        row["porosity_caliper"] = 1.0 - 1.0 / row["tau_caliper"]
    if scene == "spacer-mat":
        rep = wf.filtration(res, velocity_cm_s=10.0, particle_nm="10:5000:40")
        row["pressure_drop_Pa"] = rep.pressure_drop
        row["mpps_nm"] = rep.mpps * 1e9
        row["efficiency"] = [float(e) for e in rep.efficiency]
        row["figure_of_merit_per_Pa"] = [float(q) for q in rep.figure_of_merit]
        row["particle_nm"] = [float(p) for p in rep.particle * 1e9]
    row["wall_s"] = time.perf_counter() - t0
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("figure", choices=list(REFERENCE))
    ap.add_argument("--size-um", type=float, default=1000.0)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=None, help="JSON lines (default: <figure>.jsonl)")
    ap.add_argument("--only", nargs="+", default=None, metavar="LABEL", help="run only these points")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="overrides for every point, e.g. solver.integrator=implicit")
    ap.add_argument("--calibration", default="calibrated", choices=("calibrated", "calibrated-1mm", "calibrated-33df"),
                    help="fig2.11c: the bundled PS κ_s table (33 d_f domains, or 1 mm²)")
    a = ap.parse_args()
    out = Path(a.out or f"{a.figure}.jsonl")
    todo = [(lab, sc, ov, a.size_um, seed, a.device, tuple(a.set)) for lab, sc, ov in points(a.figure, a.calibration)
            if a.only is None or lab in a.only for seed in range(1, a.seeds + 1)]
    if not todo:
        raise SystemExit(f"no such points; {a.figure} has: {', '.join(p[0] for p in points(a.figure, a.calibration))}")
    rows = []
    with ProcessPoolExecutor(max(1, a.jobs), mp_context=mp.get_context("spawn")) as ex:
        for f in as_completed([ex.submit(run_point, *t) for t in todo]):
            row = f.result()
            with out.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            rows.append(row)
            print(f"{row['label']:<16} τ={row['dimensionless_thickness']:.2f} svf={row['svf']:.4f} "
                  f"t={row['thickness_um']:.1f} µm  ({row['wall_s']:.0f} s)", flush=True)
    ref = REFERENCE[a.figure]
    keys = ["thickness_um", "dimensionless_thickness", "svf", "porosity"]
    if a.figure == "fig2.11c":
        keys = ["thickness_caliper_um", "tau_caliper", "porosity_caliper", "thickness_um", "dimensionless_thickness"]
    if a.figure.startswith(("fig5", "dust")):
        keys = ["thickness_um", "dimensionless_thickness", "svf", "svf_bulk"]
    where = "domain size per point" if a.figure == "dust-size" else f"{a.size_um:g} µm domain"
    print(f"\n{a.figure}, {where}, {a.seeds} seed(s); 'diss.' = the dissertation's text")
    print(f"{'point':<16}" + "".join(f"{k:>24}" for k in keys))
    for lab, _, _ in points(a.figure, a.calibration):
        rs = [r for r in rows if r["label"] == lab]
        if not rs:
            continue
        cells = []
        for k in keys:
            mean = sum(r[k] for r in rs) / len(rs)
            dis = ref.get(lab, {}).get(k)
            cells.append(f"{mean:.4g}" + (f" (diss. {dis:g})" if dis is not None else ""))
        extra = f"  Eq. 2.15 τ = {rs[0]['tau_eq_2_15']:.2f}" if "tau_eq_2_15" in rs[0] else ""
        extra += f"  ΔP = {rs[0]['pressure_drop_Pa']:.3g} Pa" if "pressure_drop_Pa" in rs[0] else ""
        print(f"{lab:<16}" + "".join(f"{c:>24}" for c in cells) + extra)


if __name__ == "__main__":
    main()
