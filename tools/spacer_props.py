"""Where spacers lift a mat: the top surface over the spacers (the columns above each sphere's disc) against
elsewhere, and how deep the spacers sit (centre height over the local top), from result files.

    python tools/spacer_props.py RESULT.h5 [...]      # one JSON line per file (heights in µm)

docs/filtration.md, "The spacer sign": away from the spacers a 7 + 1 g/m² medium is a 7 g/m² fibre mat.
"""

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402


def spacer_props(path) -> dict:
    res = wf.load_result(path)
    L, H = res["domain/size_m"], res["surface/height_m"]
    n = H.shape[0]
    cell = L[0] / n
    body, pos, rad = res["beads/body"], res["beads/position_m"], res["beads/radius_m"]
    first = {b: i for i, b in reversed(list(enumerate(body)))}  # each body's first bead (a spacer is one)
    spacers = [first[b] for b in np.flatnonzero(res["bodies/kind"].astype(str) != "fiber")]
    X, Y = np.meshgrid((np.arange(n) + 0.5) * cell, (np.arange(n) + 0.5) * cell, indexing="ij")
    near = np.zeros_like(H, bool)
    zs, tops = [], []
    for i in spacers:  # the columns above each sphere's disc (minimum image)
        c, r = pos[i], rad[i]
        dx = (X - c[0] + L[0] / 2) % L[0] - L[0] / 2
        dy = (Y - c[1] + L[1] / 2) % L[1] - L[1] / 2
        disc = dx**2 + dy**2 <= r**2
        near |= disc
        zs.append(c[2])
        tops.append(H[disc].mean())
    zs, tops = np.array(zs), np.array(tops)
    return {"file": str(path), "n_spacers": len(spacers), "spacer_diameter_um": 2e6 * rad[spacers[0]],
            "mean_height_um": 1e6 * H.mean(), "over_spacers_um": 1e6 * H[near].mean(),
            "elsewhere_um": 1e6 * H[~near].mean(), "area_over_spacers": float(near.mean()),
            "max_height_um": 1e6 * H.max(), "spacer_centre_over_local_top": float(np.mean(zs / tops)),
            "spacer_centre_um_mean": 1e6 * zs.mean(),
            "highest_column_over_spacer": bool(near[np.unravel_index(np.argmax(H), H.shape)])}


if __name__ == "__main__":
    for p in sys.argv[1:]:
        r = spacer_props(p)
        print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()}))
