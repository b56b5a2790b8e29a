"""The spacer sign (issue 23 item 6; dissertation Fig. 4.6a/4.7): the bundled spacer-mat (3 µm fibres
7 g/m² + 20 µm spacers 1 g/m²) against a fibres-only mat of the same total 8 g/m², paired by seed.

    python tools/spacer_sign.py --seeds 1 2 3 --out spacer_sign.jsonl                      # CPU, 300 µm
    python tools/spacer_sign.py --size-um 600 --in-flight 16 --device cuda:0 --media spacers --seeds 1 2
    python tools/spacer_sign.py --table spacer_sign.jsonl [more.jsonl]                      # paired summary

Each run appends one JSON line to ``--out`` as it finishes (resumable: rows already there are skipped).
``--set KEY=VALUE`` (TOML value) applies to both media, e.g. ``--set solver.dt_growth=1`` for the
fixed-step check. ``--table`` prints, per (size, in flight, overrides) group, the caliper and
mean-height thickness of each medium (mean ± sd) and the paired relative difference (mean ± se).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

KEYS = ("thickness_um", "thickness_mean_um", "dimensionless_thickness", "svf", "svf_fibers", "n_spacers",
        "n_fibers", "fiber_basis_weight_gsm", "spacer_basis_weight_gsm", "max_overlap_frac", "steps",
        "friction_law", "dt_growth", "fibers_in_flight", "device", "spring_N_m_kg")


def overrides(medium: str, size_um: float, in_flight: int, seed: int, extra: dict) -> dict:
    o = {"scene.seed": seed, "domain.size_um": [size_um, size_um], "solver.fibers_in_flight": in_flight}
    if medium == "fibres-only":  # the same total basis weight, all of it fibres
        o.update({"spacers.basis_weight_gsm": 0.0, "fibers.basis_weight_gsm": 8.0})
    o.update(extra)
    return o


def run_one(medium, size_um, in_flight, seed, extra, device) -> dict:
    import warpfiber as wf

    sc = wf.load_scene("spacer-mat").with_overrides(overrides(medium, size_um, in_flight, seed, extra))
    t0 = time.perf_counter()
    s = wf.run(sc, device=device).summary
    row = {"medium": medium, "size_um": size_um, "in_flight": in_flight, "seed": seed, "set": extra}
    row.update({k: s.get(k) for k in KEYS})
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def _group(r):
    return (r.get("size_um", 300.0), r.get("in_flight", 1), json.dumps(r.get("set", {}), sort_keys=True))


def summarize(rows: list[dict]) -> list[str]:
    """Lines of the paired table, one block per group."""
    out = []
    groups: dict = {}
    for r in rows:
        groups.setdefault(_group(r), {}).setdefault(r["medium"], {})[r["seed"]] = r
    for (size, k, extra), media in sorted(groups.items()):
        out.append(f"{size:g} µm, {k} in flight, set {extra}:")
        for m, by_seed in sorted(media.items()):
            for key in ("thickness_um", "thickness_mean_um"):
                v = [r[key] for r in by_seed.values()]
                mean = sum(v) / len(v)
                sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
                out.append(f"  {m:<12} {key:<18} {mean:8.2f} ± {sd:6.2f} µm  (n={len(v)})")
        sp, fb = media.get("spacers", {}), media.get("fibres-only", {})
        both = sorted(set(sp) & set(fb))
        for key in ("thickness_um", "thickness_mean_um"):
            d = [100.0 * (sp[s][key] / fb[s][key] - 1.0) for s in both]
            if d:
                mean = sum(d) / len(d)
                se = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1) / len(d)) if len(d) > 1 else math.nan
                out.append(f"  paired {key:<18} " + ", ".join(f"{x:+.1f}" for x in d) +
                           f" %  -> {mean:+.1f} % ± {se:.1f} % se (seeds {both})")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size-um", type=float, default=300.0)
    ap.add_argument("--in-flight", type=int, default=1)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--media", nargs="+", default=["spacers", "fibres-only"], choices=["spacers", "fibres-only"])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", default="spacer_sign.jsonl")
    ap.add_argument("--table", nargs="+", metavar="JSONL", help="only print the paired summary of these files")
    a = ap.parse_args(argv)
    if a.table:
        rows = [json.loads(line) for p in a.table for line in Path(p).read_text().splitlines() if line.strip()]
        print("\n".join(summarize(rows)))
        return 0
    extra = {}
    for kv in a.set:
        k, v = kv.split("=", 1)
        extra[k] = tomllib.loads(f"v = {v}")["v"]
    out = Path(a.out)
    rows = [json.loads(line) for line in out.read_text().splitlines() if line.strip()] if out.exists() else []
    done = {(r["medium"], r["seed"], _group(r)) for r in rows}
    for seed in a.seeds:
        for medium in a.media:
            probe = {"size_um": a.size_um, "in_flight": a.in_flight, "set": extra}
            if (medium, seed, _group(probe)) in done:
                continue
            r = run_one(medium, a.size_um, a.in_flight, seed, extra, a.device)
            with out.open("a") as f:
                f.write(json.dumps(r) + "\n")
            print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
