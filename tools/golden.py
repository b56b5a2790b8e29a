"""Golden results: every bundled scene (and the code paths the refactors touch) at a small size on
the CPU, summarised as its summary keys and a hash of every result array.

    python tools/golden.py --write      # record tests/data/golden_cpu.json from the code as it is
    python tools/golden.py              # compare the code as it is against the record (a table)

``tests/test_golden.py`` runs the same comparison. Bit-identity is a property of one machine (Warp
compiles CPU kernels for the host's instruction set), so the record carries a fingerprint of the
machine, Python and Warp; on another fingerprint the test says so and compares nothing.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "tests" / "data" / "golden_cpu.json"
TIMING_SUFFIXES = ("wall_s", "engine_s")  # wall_s, engine_s, jet_engine_s, ...
NOT_RESULTS = {"device", "warpfiber_version"}

SMALL_MAT = {"domain.size_um": [40.0, 40.0], "fibers.basis_weight_gsm": 1.0}
JET_200 = {"jet.insert_length_um": 200.0, "jet.max_segment_um": 8000.0}
# name -> (bundled scene, overrides)
CASES = {
    "ps-mat": ("ps-mat", SMALL_MAT),
    "ps-mat-implicit": ("ps-mat", {**SMALL_MAT, "solver.integrator": "implicit"}),
    "ps-mat-implicit-pcr": ("ps-mat", {**SMALL_MAT, "solver.integrator": "implicit", "solver.implicit_solver": "pcr"}),
    "ps-mat-in-flight-4": ("ps-mat", {**SMALL_MAT, "solver.integrator": "implicit", "solver.fibers_in_flight": 4,
                                      "domain.size_um": [60.0, 60.0]}),
    "ps-mat-brute": ("ps-mat", {**SMALL_MAT, "solver.contact_search": "brute"}),
    # friction on velocities only and the table's κ_s at 3 µm as it was, the defaults until 2026-12-22: the
    # record of ps-mat before then, but for its finite-size warning (a numeric κ_s is not the table's claim)
    "ps-mat-velocity-friction": ("ps-mat", {**SMALL_MAT, "solver.position_friction": False,
                                            "fibers.spring_N_m_kg": 9.421041780996234e19}),
    "ps-mat-nonsquare": ("ps-mat", {**SMALL_MAT, "domain.size_um": [40.0, 56.0], "fibers.length_um": 34.0}),
    "ps-polydisperse-mat": ("ps-polydisperse-mat", {"domain.size_um": [60.0, 60.0], "fibers.basis_weight_gsm": 1.5}),
    "ps-polydisperse-in-flight-3": ("ps-polydisperse-mat", {"domain.size_um": [80.0, 80.0], "fibers.basis_weight_gsm": 1.5,
                                                            "solver.fibers_in_flight": 3, "solver.implicit_solver": "pcr"}),
    # explicit, as recorded before "auto" chose the implicit step for curls (2026-12-18)
    "pcl-curly-mat": ("pcl-curly-mat", {"fibers.length_um": 150.0, "fibers.basis_weight_gsm": 0.014,
                                        "solver.integrator": "symplectic"}),
    "pcl-curly-mat-implicit": ("pcl-curly-mat", {"fibers.length_um": 150.0, "fibers.basis_weight_gsm": 0.014}),
    # the old law at the old rest threshold (the scene takes 3e-3 since 2026-12-23): the record from before both
    "pcl-curly-mat-velocity-friction": ("pcl-curly-mat", {"fibers.length_um": 150.0, "fibers.basis_weight_gsm": 0.014,
                                                          "solver.position_friction": False,
                                                          "solver.rest_speed_frac": 1e-3}),
    "spacer-mat": ("spacer-mat", {"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 1.0,
                                  "spacers.basis_weight_gsm": 1.0, "solver.integrator": "implicit"}),
    "dust-spherocylinder": ("dust-spherocylinder", {"domain.size_um": [100.0, 100.0]}),
    "dust-brick": ("dust-brick", {"domain.size_um": [100.0, 100.0]}),
    "dust-dandelion": ("dust-dandelion", {"domain.size_um": [100.0, 100.0]}),
    "dust-dandelion-brute": ("dust-dandelion", {"domain.size_um": [100.0, 100.0], "solver.contact_search": "brute"}),
    "dust-brick-nonsquare": ("dust-brick", {"domain.size_um": [80.0, 120.0]}),
    "dust-dynamic": ("dust-brick", {"domain.size_um": [60.0, 60.0], "dust.mode": "dynamic",
                                    "dust.basis_weight_gsm": 10.0}),
    "ps-jet": ("ps-jet", JET_200),
    "pcl-jet": ("pcl-jet", {"jet.collect_ms": 0.0}),
    "ps-process": ("ps-process", {**JET_200, "domain.size_um": [120.0, 120.0], "fibers.basis_weight_gsm": 2.0,
                                  "fibers.spring_N_m_kg": 1e13}),
}


def fingerprint() -> dict:
    import warp

    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"machine": platform.machine(), "cpu": cpu, "python": platform.python_version(),
            "warp": warp.__version__, "numpy": np.__version__}


def digest(result) -> dict:
    """Summary keys (timing left out) and a sha1 of each array's bytes."""
    summary = {k: v for k, v in result.summary.items() if k not in NOT_RESULTS and not k.endswith(TIMING_SUFFIXES)}
    arrays = {k: hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest()[:16] + f" {a.dtype}{list(a.shape)}"
              for k, a in sorted(result.arrays.items())}
    return json.loads(json.dumps({"summary": summary, "arrays": arrays}, default=str))


def run_case(name: str) -> dict:
    import warpfiber as wf

    scene, ov = CASES[name]
    t0 = time.perf_counter()
    res = wf.run(wf.load_scene(scene).with_overrides(ov), device="cpu")
    out = digest(res)
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    return out


def differences(want: dict, got: dict) -> list[str]:
    diff = []
    for part in ("summary", "arrays"):
        for k in sorted(set(want[part]) | set(got[part])):
            if want[part].get(k) != got[part].get(k):
                diff.append(f"{part}/{k}: {want[part].get(k)!r} -> {got[part].get(k)!r}")
    return diff


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="record the golden results")
    ap.add_argument("cases", nargs="*", help="cases (default all)")
    args = ap.parse_args(argv)
    names = args.cases or list(CASES)
    if args.write:
        record = {"fingerprint": fingerprint(), "cases": {}}
        if RECORD.exists():
            old = json.loads(RECORD.read_text())
            if old.get("fingerprint") == record["fingerprint"]:
                record["cases"] = old["cases"]
        for n in names:
            record["cases"][n] = run_case(n)
            print(f"{n:<24} {record['cases'][n]['wall_s']:>7.2f} s", flush=True)
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        RECORD.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
        return 0
    record = json.loads(RECORD.read_text())
    same = record["fingerprint"] == fingerprint()
    print(f"record {RECORD.name}: fingerprint {'matches' if same else 'differs'}: {record['fingerprint']}")
    bad = 0
    for n in names:
        got = run_case(n)
        d = differences(record["cases"][n], got)
        bad += bool(d)
        print(f"{n:<24} {got['wall_s']:>7.2f} s  {'identical' if not d else f'{len(d)} differences'}")
        for line in d[:6]:
            print("    " + line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
