"""Necks in a jet's snapshots (docs/jet.md, "Where it is made: necking in the drying zone" and "Drying that
converges"): the segments far thinner than their neighbours at the same depth below the nozzle.

    python tools/jet_necks.py ps-jet.h5 [more.h5 ...] [--from-ms 11 --to-ms 14] [-o necks.json]

For every snapshot between ``--from-ms`` and ``--to-ms`` the segments 0.2-5 cm below the nozzle are binned by
depth; a segment thinner than ``--fraction`` (0.5) of its bin's median radius counts as a neck. A snapshot stores
each bead's radius as the mean of its two segments' (``/jet/snapshots/radius_m``; the first bead its segment's), so
the segment radii are recovered exactly from that recurrence; depths are from the highest bead stored (the newest, within
one insertion length of the nozzle). Prints one line per file and, with ``-o``, writes JSON atomically (never over an input).
"""

from __future__ import annotations

import argparse
import json
import sys

import h5py
import numpy as np

from warpfiber.errors import BadInputError
from warpfiber.results import atomic_write_text
from warpfiber.safety import same_file

EDGES_CM = [0.2, 0.3, 0.5, 0.7, 1.0, 1.3, 1.6, 2.0, 3.0, 5.0]


def segment_radii(bead_radius: np.ndarray) -> np.ndarray:
    """(n,) segment radii (m) from the snapshot's (n,) bead radii, a_b[0] = a_s[0], a_b[i] = (a_s[i] + a_s[i-1])/2."""
    r = np.empty_like(bead_radius)
    r[0] = bead_radius[0]
    for i in range(1, len(bead_radius)):
        r[i] = 2.0 * bead_radius[i] - r[i - 1]
    return r


def necks(path: str, t0: float, t1: float, fraction: float) -> dict:
    with h5py.File(path, "r") as f:
        g = f["jet/snapshots"]
        t, off, pos, rad = g["time_s"][:], g["offsets"][:], g["position_m"][:], g["radius_m"][:]
    edges = np.array(EDGES_CM) * 1e-2
    top = float(pos[:, 2].max())  # the nozzle's height within one insertion length (the newest bead)
    snaps = np.nonzero((t >= t0) & (t <= t1))[0]
    total, thin = 0, np.zeros(len(edges) - 1, int)
    for k in snaps:
        p, rb = pos[off[k]:off[k + 1]], rad[off[k]:off[k + 1]]
        if len(rb) < 3:
            continue
        r = segment_radii(rb)
        mid = 0.5 * (p + np.vstack([p[1:], p[-1:]]))  # segment i spans beads i and i + 1 (the last: the nozzle's)
        zone = np.digitize(top - mid[:, 2], edges) - 1
        for b in range(len(edges) - 1):
            m = zone == b
            if m.sum() < 3:
                continue
            total += int(m.sum())
            thin[b] += int((r[m] < fraction * np.median(r[m])).sum())
    return {"file": path, "snapshots": int(len(snaps)), "segments": total, "necks": int(thin.sum()),
            "neck_percent": 100.0 * thin.sum() / max(total, 1), "necks_by_zone": thin.tolist(),
            "zones_below_nozzle_cm": EDGES_CM, "fraction": fraction, "window_ms": [t0 * 1e3, t1 * 1e3]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--from-ms", type=float, default=11.0)
    ap.add_argument("--to-ms", type=float, default=14.0)
    ap.add_argument("--fraction", type=float, default=0.5)
    ap.add_argument("-o", "--out")
    a = ap.parse_args(argv)
    if a.out and any(same_file(a.out, path) for path in a.files):
        print(f"-o {a.out} names one of the input files: it would be written over", file=sys.stderr)
        return 2
    rows = []
    for path in a.files:
        try:
            r = necks(path, a.from_ms * 1e-3, a.to_ms * 1e-3, a.fraction)
        except (OSError, KeyError) as e:
            print(f"{path}: not a jet result with snapshots ({e})", file=sys.stderr)
            return 2
        rows.append(r)
        print(f"{path}: {r['snapshots']} snapshots, {r['segments']} segments, {r['necks']} necks "
              f"({r['neck_percent']:.2f} %), by zone {r['necks_by_zone']}")
    if a.out:
        try:
            atomic_write_text(a.out, json.dumps(rows, indent=1) + "\n")
        except BadInputError as e:
            print(f"-o {a.out}: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
