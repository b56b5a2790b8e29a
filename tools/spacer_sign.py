"""The spacer sign (issue 23 item 6; dissertation Fig. 4.6a/4.7): the bundled spacer-mat (3 µm fibres
7 g/m² + 20 µm spacers 1 g/m²) against a fibres-only mat of the same total 8 g/m², paired by seed.
``--spacer-gsm W`` / ``--spacer-um D`` make the spacer medium W g/m² of D µm spheres and 8 − W g/m² of fibres
(Fig. 4.6a's other points); each is paired with the same fibres-only twin.

    python tools/spacer_sign.py --seeds 1 2 3 --out spacer_sign.jsonl                      # CPU, 300 µm
    python tools/spacer_sign.py --size-um 600 --in-flight 16 --device cuda:0 --media spacers --seeds 1 2
    python tools/spacer_sign.py --media spacers --spacer-gsm 2 --spacer-um 40 --seeds 2 --progress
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
        "friction_law", "dt_growth", "fibers_in_flight", "device", "spring_N_m_kg", "n_unsettled")


TOTAL_GSM = 8.0  # g/m², fibres and spacers together (Fig. 4.6a)
BUNDLED = (1.0, 20.0)  # the bundled spacer-mat's spacers: g/m², µm


def overrides(medium: str, size_um: float, in_flight: int, seed: int, extra: dict,
              spacer: tuple[float, float] = BUNDLED) -> dict:
    """Scene overrides of one run; ``spacer`` (g/m², µm) of the spacer medium, its fibres the rest of 8 g/m²."""
    o = {"scene.seed": seed, "domain.size_um": [size_um, size_um], "solver.fibers_in_flight": in_flight}
    if medium == "fibres-only":  # the same total basis weight, all of it fibres
        o.update({"spacers.basis_weight_gsm": 0.0, "fibers.basis_weight_gsm": TOTAL_GSM})
    elif spacer != BUNDLED:
        gsm, um = spacer
        if not 0.0 < gsm < TOTAL_GSM:
            raise SystemExit(f"--spacer-gsm must lie in (0, {TOTAL_GSM:g}) g/m², got {gsm:g}")
        o.update({"spacers.basis_weight_gsm": gsm, "spacers.diameter_um": um,
                  "fibers.basis_weight_gsm": TOTAL_GSM - gsm})
    o.update(extra)
    return o


def _spacer_keys(medium: str, spacer: tuple[float, float]) -> dict:
    """The row keys that name a spacer medium other than the bundled one (none for the others)."""
    return {"spacer_gsm": spacer[0], "spacer_um": spacer[1]} if medium == "spacers" and spacer != BUNDLED else {}


def run_one(medium, size_um, in_flight, seed, extra, device, spacer=BUNDLED, progress=False) -> dict:
    import warpfiber as wf

    sc = wf.load_scene("spacer-mat").with_overrides(overrides(medium, size_um, in_flight, seed, extra, spacer))
    t0 = time.perf_counter()
    s = wf.run(sc, device=device, progress=progress).summary
    row = {"medium": medium, "size_um": size_um, "in_flight": in_flight, "seed": seed, "set": extra}
    row.update(_spacer_keys(medium, spacer))
    row.update({k: s.get(k) for k in KEYS})
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def _group(r):
    return (r.get("size_um", 300.0), r.get("in_flight", 1), json.dumps(r.get("set", {}), sort_keys=True))


def _medium(r) -> str:
    """The medium's label: "fibres-only", "spacers" (the bundled 1 g/m² of 20 µm) or "spacers W g/m² D µm"."""
    if r["medium"] != "spacers" or r.get("spacer_gsm") is None:
        return r["medium"]
    return f"spacers {r['spacer_gsm']:g} g/m² {r['spacer_um']:g} µm"


def summarize(rows: list[dict]) -> list[str]:
    """Lines of the paired table, one block per group; every spacer medium paired with the fibres-only twin."""
    out = []
    groups: dict = {}
    for r in rows:
        groups.setdefault(_group(r), {}).setdefault(_medium(r), {})[r["seed"]] = r
    for (size, k, extra), media in sorted(groups.items()):
        out.append(f"{size:g} µm, {k} in flight, set {extra}:")
        for m, by_seed in sorted(media.items()):
            for key in ("thickness_um", "thickness_mean_um"):
                v = [r[key] for r in by_seed.values()]
                mean = sum(v) / len(v)
                sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
                out.append(f"  {m:<24} {key:<18} {mean:8.2f} ± {sd:6.2f} µm  (n={len(v)})")
        fb = media.get("fibres-only", {})
        for m, sp in sorted(media.items()):
            both = sorted(set(sp) & set(fb)) if m != "fibres-only" else []
            for key in ("thickness_um", "thickness_mean_um"):
                d = [100.0 * (sp[s][key] / fb[s][key] - 1.0) for s in both]
                if d:
                    mean = sum(d) / len(d)
                    se = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1) / len(d)) if len(d) > 1 else math.nan
                    out.append(f"  paired {m} {key:<18} " + ", ".join(f"{x:+.1f}" for x in d) +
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
    ap.add_argument("--spacer-gsm", type=float, default=BUNDLED[0], help="the spacer medium's spacers, g/m² "
                    f"(its fibres: {TOTAL_GSM:g} minus this)")
    ap.add_argument("--spacer-um", type=float, default=BUNDLED[1], help="the spacers' diameter, µm")
    ap.add_argument("--progress", action="store_true", help="a progress line on stderr as fibres freeze")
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
    spacer = (a.spacer_gsm, a.spacer_um)
    done = {(_medium(r), r["seed"], _group(r)) for r in rows}
    for seed in a.seeds:
        for medium in a.media:
            probe = {"medium": medium, "size_um": a.size_um, "in_flight": a.in_flight, "set": extra,
                     **_spacer_keys(medium, spacer)}
            if (_medium(probe), seed, _group(probe)) in done:
                continue
            r = run_one(medium, a.size_um, a.in_flight, seed, extra, a.device, spacer, a.progress)
            with out.open("a") as f:
                f.write(json.dumps(r) + "\n")
            print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
