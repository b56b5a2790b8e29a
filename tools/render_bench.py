"""Render cost at full size (issue 26): a 1 mm² stand-in mat with the bead count of the calibrated
ps-mat (4.35 M beads: straight fibres, ``bench.synthetic_mat`` resampled) seen from the top at 2048²,
BVH build included; one JSON line per case.

    python tools/render_bench.py [--device cpu] [--beads 4350000] [--width 2048] [--out F.json]
"""
import argparse
import json
import time

import numpy as np

from warpfiber.bench import synthetic_mat
from warpfiber.render import render

p = argparse.ArgumentParser()
p.add_argument("--device", default="cpu")
p.add_argument("--beads", type=int, default=4_350_000)
p.add_argument("--width", type=int, default=2048)
p.add_argument("--size-um", type=float, default=1000.0)
p.add_argument("--out")
a = p.parse_args()
res = synthetic_mat(a.size_um, 3.0, 4.0, 1200.0, 78.0)
off = res["fibers/offsets"]
n_f = len(off) - 1
per = max(2, a.beads // n_f)
x = res["beads/position_m"].reshape(n_f, -1, 3)
s = np.linspace(0.0, 1.0, per)
x = x[:, :1] + (x[:, -1:] - x[:, :1]) * s[None, :, None]  # the same straight fibres, finer beads
res.arrays.update({"beads/position_m": x.reshape(-1, 3), "beads/radius_m": np.full(n_f * per, 1.5e-6),
                   "beads/body": np.repeat(np.arange(n_f), per), "fibers/offsets": np.arange(n_f + 1) * per})
render(res, view="top", width=64, device=a.device)  # compile outside the timing
t0 = time.perf_counter()
img = render(res, view="top", width=a.width, device=a.device)
row = {**img.info, "beads": int(n_f * per), "fibers": n_f, "total_s": time.perf_counter() - t0,
       "coverage": float((np.asarray(img)[..., 3] > 0).mean())}
print(json.dumps(row), flush=True)
if a.out:
    json.dump(row, open(a.out, "w"), indent=1)
