"""Plots of one jet result (``/jet`` of a ``kind = "jet"`` or ``"process"`` result file): the
dissertation's Figs. 2.7 / 3.5a (the jet in 3-D at a few times), 2.8b / 3.6a (local diameter along
the jet), 2.9 / 3.5b (axial and radial bead speed along the jet) and the deposition points.

    warpfiber run ps-cone-jet -o cone.h5
    python tools/jet_plot.py cone.h5 [--times 1 2 5] [--out DIR]

Distances are from the nozzle along the axis (H − z). The profiles are of the last snapshot before
the leading bead landed (the dissertation's moment of contact), or the last one if it never did.
Prints each plotted snapshot's numbers; writes DIR/<scene>_jet.png and DIR/<scene>_jet.json.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402


def snapshots(res):
    """[(t s, x (n,3) m, a (n,) m, v (n,3) m/s)] from the CSR ``/jet/snapshots``."""
    off = res["jet/snapshots/offsets"]
    t = res["jet/snapshots/time_s"]
    x, a, v = (res[f"jet/snapshots/{k}"] for k in ("position_m", "radius_m", "velocity_m_s"))
    return [(t[k], x[off[k]:off[k + 1]], a[off[k]:off[k + 1]], v[off[k]:off[k + 1]]) for k in range(len(t))]


def profile(snap, H):
    """Distance from the nozzle (m), local diameter (m), axial and radial speed (m/s) along one snapshot,
    nozzle end first (bead 0 leads)."""
    t, x, a, v = snap
    order = np.argsort(H - x[:, 2])
    return (H - x[order, 2], 2 * a[order], np.abs(v[order, 2]), np.hypot(v[order, 0], v[order, 1]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("result")
    ap.add_argument("--times", type=float, nargs="+", default=[1.0, 2.0], help="ms; the landing one is added")
    ap.add_argument("--out", default=".")
    a = ap.parse_args()
    res = wf.load_result(a.result)
    if "jet/snapshots/offsets" not in res.arrays:
        sys.exit(f"{a.result}: no /jet in this result (kind = {res.summary.get('kind')!r}); run a jet scene")
    H = res.scene["jet"]["distance_cm"] * 1e-2
    snaps = snapshots(res)
    t_land = res.summary["flight_time_ms"] * 1e-3
    before = [s for s in snaps if s[0] <= t_land] or snaps
    land = before[-1]
    picks = [min(snaps, key=lambda s: abs(s[0] - 1e-3 * ms)) for ms in a.times] + [land]
    name = res.summary.get("scene", Path(a.result).stem)
    out = {"scene": name, "flight_time_ms": res.summary["flight_time_ms"], "snapshots": []}
    print(f"{name}: flight {res.summary['flight_time_ms']:.3f} ms; snapshots plotted:")
    print(f"  {'t ms':>7} {'beads':>6} {'tip z cm':>9} {'max r cm':>9} {'d near nozzle um':>17} {'d at tip um':>12}"
          f" {'|v_z| max':>10} {'v_r max':>8}")
    for s in picks:
        dist, d, vz, vr = profile(s, H)
        row = {"t_ms": 1e3 * s[0], "beads": len(d), "tip_z_cm": 1e2 * float(s[1][:, 2].min()),
               "max_radius_cm": 1e2 * float(np.hypot(s[1][:, 0], s[1][:, 1]).max()),
               "d_nozzle_um": 1e6 * float(d[0]), "d_tip_um": 1e6 * float(d[-1]),
               "vz_max_m_s": float(vz.max()), "vr_max_m_s": float(vr.max())}
        out["snapshots"].append(row)
        print(f"  {row['t_ms']:>7.3f} {row['beads']:>6d} {row['tip_z_cm']:>9.3f} {row['max_radius_cm']:>9.3f} "
              f"{row['d_nozzle_um']:>17.3g} {row['d_tip_um']:>12.3g} {row['vz_max_m_s']:>10.3g} {row['vr_max_m_s']:>8.3g}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(15, 9))
    ax3 = fig.add_subplot(2, 3, 1, projection="3d")
    for s in picks:
        ax3.plot(1e2 * s[1][:, 0], 1e2 * s[1][:, 1], 1e2 * s[1][:, 2], lw=0.8, label=f"{1e3 * s[0]:.2f} ms")
    ax3.set_xlabel("x (cm)")
    ax3.set_ylabel("y (cm)")
    ax3.set_zlabel("z (cm)")
    ax3.set_zlim(0, 1e2 * H)
    ax3.legend(fontsize=7)
    ax3.set_title("jet (Figs. 2.7, 3.5a)")
    dist, d, vz, vr = profile(land, H)
    ax = fig.add_subplot(2, 3, 2)
    ax.semilogy(1e2 * dist, 1e6 * d, ".", ms=2)
    ax.set_xlabel("distance from the nozzle (cm)")
    ax.set_ylabel("local diameter (µm)")
    ax.set_title(f"diameter at {1e3 * land[0]:.2f} ms (Figs. 2.8b, 3.6a)")
    ax = fig.add_subplot(2, 3, 3)
    ax.plot(1e2 * dist, vz, ".", ms=2, label="axial |v_z|")
    ax.plot(1e2 * dist, vr, ".", ms=2, label="radial")
    ax.set_xlabel("distance from the nozzle (cm)")
    ax.set_ylabel("bead speed (m/s)")
    ax.legend(fontsize=7)
    ax.set_title("velocity (Figs. 2.9, 3.5b)")
    ax = fig.add_subplot(2, 3, 4)
    if "jet/deposits/position_m" in res.arrays and len(res["jet/deposits/position_m"]):
        p = res["jet/deposits/position_m"]
        sc = ax.scatter(1e2 * p[:, 0], 1e2 * p[:, 1], c=1e3 * res["jet/deposits/time_s"], s=3)
        fig.colorbar(sc, ax=ax, label="landing time (ms)")
        ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_title("deposition points")
    ax = fig.add_subplot(2, 3, 5)
    if "jet/deposits/radius_m" in res.arrays and len(res["jet/deposits/radius_m"]) > 1:
        dl = 2e6 * res["jet/deposits/radius_m"]
        ax.hist(dl, bins=np.geomspace(dl.min(), dl.max(), 40))
        ax.set_xscale("log")
    ax.set_xlabel("landed diameter, wet (µm)")
    ax.set_title("landed stream")
    fig.suptitle(f"{name} ({a.result})")
    fig.tight_layout()
    Path(a.out).mkdir(parents=True, exist_ok=True)
    png = Path(a.out) / f"{name}_jet.png"
    fig.savefig(png, dpi=110)
    (Path(a.out) / f"{name}_jet.json").write_text(json.dumps(out, indent=1))
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
