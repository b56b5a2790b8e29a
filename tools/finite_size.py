"""Finite-size study of the PS mat calibration (issue 23): the caliper dimensionless thickness
τ = t_caliper ρ / W against the domain size, at fixed physics (the full-size κ_s table), several
seeds per point, on the CPU.

    python tools/finite_size.py --sizes 100 200 300 500 1000 --diameters 3 5 --seeds 3 \
        --seeds-large 1 --large 600 -o docs/data/finite_size_cpu.jsonl
    python tools/finite_size.py --plot docs/img/finite_size.png -o docs/data/finite_size_cpu.jsonl

Each run appends one JSON line (resumable: rows already in the file are skipped), with the caliper
and mean-surface thickness, both τ, SVF and porosity over the caliper box, and the wall time.

Another bundled mat scene at its own physics (issue 23 item 5, the curly PCL mat), on any device:

    python tools/finite_size.py --scene pcl-curly-mat --sizes 200 300 500 --seeds 1 \
        -o docs/data/pcl_curly_finite_size.jsonl [--device cuda:0 --set solver.fibers_in_flight=8]

With --scene, the scene's own fibre diameter, stiffness and integrator are kept (--diameters is ignored).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402

SPRING = "calibrated-1mm"  # the full-size table: the physics held fixed while the domain changes


def run(d_um: float | None, size_um: float, seed: int, scene: str = "ps-mat", device: str = "cpu",
        sets: dict | None = None, progress: bool = False) -> dict:
    """One mat; `d_um` None keeps the scene's own fibres, stiffness and integrator."""
    over = {"domain.size_um": [size_um, size_um], "scene.seed": seed}
    if d_um is not None:
        over.update({"fibers.diameter_um": d_um, "fibers.spring_N_m_kg": SPRING, "solver.integrator": "implicit"})
    over.update(sets or {})
    sc = wf.load_scene(scene).with_overrides(over)
    t0 = time.perf_counter()
    res = wf.run(sc, device=device, progress=progress)
    s = res.summary
    rho = sc["fibers"]["density_kg_m3"]
    w = s["basis_weight_gsm"] * 1e-3
    t_cal = s["thickness_caliper_um"] * 1e-6
    t_mean = s.get("thickness_mean_um", s["thickness_um"]) * 1e-6
    svf_cal = w / (rho * t_cal)
    return {"scene": scene, "device": device, "set": sets or {}, "steps": s.get("steps"),
            "diameter_um": sc["fibers"]["diameter_um"], "size_um": size_um, "seed": seed,
            "spring_N_m_kg": s["spring_N_m_kg"],
            "n_fibers": s["n_fibers"], "thickness_caliper_um": t_cal * 1e6, "thickness_mean_um": t_mean * 1e6,
            "tau_caliper": t_cal * rho / w, "tau_mean": t_mean * rho / w, "svf_caliper": svf_cal,
            "porosity_caliper": 1 - svf_cal, "max_overlap_frac": s["max_overlap_frac"],
            "friction_law": s.get("friction_law", "velocity"), "dt_growth": s.get("dt_growth"),
            "wall_s": round(time.perf_counter() - t0, 2)}


def table(rows: list[dict]) -> dict:
    """{(d, L): (mean τ_cal, sd, n)}."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["diameter_um"], r["size_um"]), []).append(r["tau_caliper"])
    out = {}
    for k, v in sorted(groups.items()):
        m = sum(v) / len(v)
        sd = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
        out[k] = (m, sd, len(v))
    return out


def plot(rows: list[dict], path: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = table(rows)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for d in sorted({k[0] for k in t}):
        pts = sorted((k[1], *t[k]) for k in t if k[0] == d)
        ax.errorbar([p[0] for p in pts], [p[1] for p in pts], yerr=[p[2] for p in pts], marker="o", capsize=3,
                    label=f"{d:g} µm")
    ax.set_xscale("log")
    ax.set_xlabel("domain side (µm)")
    ax.set_ylabel("caliper τ = t ρ / W")
    laws = sorted({r.get("friction_law", "velocity") for r in rows})
    scenes = sorted({r.get("scene", "ps-mat") for r in rows})
    what = "PS mat, full-size κ_s table" if scenes == ["ps-mat"] else ", ".join(scenes) + " at its own κ_s"
    ax.set_title(f"{what}: τ against the domain (mean ± sd over seeds)\n"
                 f"friction: {', '.join(laws)}", fontsize=8)
    ax.legend(title="fibre diameter", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=float, nargs="*", default=[100, 200, 300, 500, 1000])
    ap.add_argument("--diameters", type=float, nargs="*", default=[3.0, 5.0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds per point up to --large")
    ap.add_argument("--seeds-large", type=int, default=1, help="seeds per point above --large µm")
    ap.add_argument("--first-seed", type=int, default=1,
                    help="the points' seeds are this one and the next (--seeds 1 --first-seed 2: seed 2 alone)")
    ap.add_argument("--large", type=float, default=600.0)
    ap.add_argument("-o", "--out", default="finite_size.jsonl")
    ap.add_argument("--plot", help="only plot the rows of --out to this PNG")
    ap.add_argument("--scene", help="another bundled mat scene, run at its own fibres and stiffness")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="scene overrides (TOML values)")
    ap.add_argument("--progress", action="store_true", help="a progress bar on stderr")
    a = ap.parse_args(argv)
    import tomllib

    sets = {k: tomllib.loads(f"v = {v}")["v"] for k, v in (kv.split("=", 1) for kv in a.set)}
    out = Path(a.out)
    rows = [json.loads(line) for line in out.read_text().splitlines() if line.strip()] if out.exists() else []
    if a.plot:
        plot(rows, a.plot)
        for (d, L), (m, sd, n) in table(rows).items():
            print(f"{d:4g} µm  {L:6g} µm  τ_cal {m:6.2f} ± {sd:4.2f}  (n={n})")
        return 0
    def key(r):
        return (r.get("scene", "ps-mat"), r.get("device", "cpu"), json.dumps(r.get("set", {}), sort_keys=True),
                r["diameter_um"] if a.scene is None else None, r["size_um"], r["seed"])

    done = {key(r) for r in rows}
    scene = a.scene or "ps-mat"
    for L in sorted(a.sizes):
        for d in (a.diameters if a.scene is None else [None]):
            for seed in range(a.first_seed, a.first_seed + (a.seeds if L <= a.large else a.seeds_large)):
                if (scene, a.device, json.dumps(sets, sort_keys=True), d, L, seed) in done:
                    continue
                r = run(d, L, seed, scene, a.device, sets, a.progress)
                with out.open("a") as f:
                    f.write(json.dumps(r) + "\n")
                print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
