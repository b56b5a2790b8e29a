"""Regression benchmark: the quick bench of an earlier commit and of this tree, in one run.

    python tools/bench_compare.py [--ref HEAD~1] [--device cpu] [--json out.json]

Extracts ``--ref`` with ``git archive`` into a temporary folder, runs ``warpfiber bench --quick
--json`` there and here one after the other on the same machine, and prints for every row present
in both (same case and variant) the throughput ratio new / old and both errors. Ratios from one run
are what to quote; absolute times depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def bench(tree: Path, device: str) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-m", "warpfiber", "bench", "--quick", "--json", "--device", device],
                         cwd=tree, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])["cases"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", default="HEAD~1")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", a.ref], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        old = bench(Path(tmp), a.device)
    new = bench(ROOT, a.device)
    key = lambda r: (r["case"], r["variant"])  # noqa: E731
    old_by = {key(r): r for r in old}
    rows = []
    print(f"{'case':<20} {'variant':<48} {'new/old':>8} {'err old':>9} {'err new':>9}")
    for r in new:
        o = old_by.get(key(r))
        if o is None:
            continue
        ratio = r["throughput"] / o["throughput"]
        rows.append({"case": r["case"], "variant": r["variant"], "ratio": ratio, "error_old": o["error"],
                     "error_new": r["error"]})
        print(f"{r['case']:<20} {r['variant'][:48]:<48} {ratio:8.3f} {o['error']:9.2e} {r['error']:9.2e}")
    if a.json:
        Path(a.json).write_text(json.dumps({"ref": a.ref, "device": a.device, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
