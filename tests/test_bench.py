"""`warpfiber bench --quick --json`: the contract's row keys, and the errors it reports mean what they say."""

import json

import numpy as np

import warpfiber.bench as bench
from warpfiber.cli import main

KEYS = {"case", "device", "variant", "wall_s", "throughput", "throughput_unit", "error", "error_metric"}


def test_bench_quick_json(capsys, tmp_path):
    out = tmp_path / "bench.json"
    plot = tmp_path / "bench.png"
    assert main(["bench", "--quick", "--json", "--device", "cpu", "-o", str(out), "--plot", str(plot)]) == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert json.loads(out.read_text()) == doc and doc["complete"] is True and "flow" in doc["sections_done"]
    rows = doc["cases"]
    assert rows and all(KEYS <= set(r) for r in rows)
    assert all(r["throughput"] > 0 and r["wall_s"] > 0 for r in rows)
    by = {}
    for r in rows:
        by.setdefault(r["case"], []).append(r)
    # the oracles agree exactly; halving the step shrinks the error against the converged reference
    assert all(r["error"] < 1e-9 for r in by["mat/contact-search"] + by["dust/ballistic"] + by["mat/spacers"])
    # each jet of a batch keeps its own frames: the batch is the jets one at a time, exactly
    assert all(r["error"] == 0.0 for r in by["jet/batch"])
    # a bending jet runs through its bunched top at the default step, its tip within 1 % of a 5x finer step's
    bd = by["jet/bending"]
    assert len(bd) == 3 and "failed" not in bd[0] and bd[0]["error"] < 0.01 and bd[1]["error"] < 0.01
    # the jet's force kernel alone is the NumPy sum of the same Coulomb, nozzle and field forces (round-off)
    ck = by["jet/coulomb-kernel"]
    assert len(ck) == 1 and ck[0]["error"] < 1e-12 and ck[0]["throughput_unit"] == "Coulomb pairs/s"
    # the frozen-neighbour list gives the grid walk's mat bit for bit
    fz = by["mat/frozen-list"]
    assert len(fz) == 2 and fz[0]["error"] == 0.0 and fz[1]["error"] == 0.0
    # the capsule-filtered contact lists give the mat of every capsule tested, bit for bit
    cf = by["mat/capsule-filter"]
    assert len(cf) == 2 and cf[0]["error"] == 0.0 and cf[1]["error"] == 0.0
    # and so does the curl's own band left out of its list and proven out of reach at every step
    cb = by["mat/contact-band"]
    assert len(cb) == 2 and cb[0]["error"] == 0.0 and cb[1]["error"] == 0.0
    # the polydisperse engine with every fibre alike is the monodisperse deposit exactly
    pd = by["mat/polydisperse"]
    assert len(pd) == 3 and pd[0]["error"] == 0.0 and pd[1]["error"] == 0.0
    # the curly mat's two paths sum the frozen contacts in another order: rounding (6e-10 d_f here),
    # which its many self-contacts carry along; a missed contact would be ~1e-2 d_f or more
    assert all(r["error"] < 1e-6 for r in by["mat/curly"])
    e = [r["error"] for r in by["mat/crossing"]]
    assert e[1] < e[0] < 0.05
    # fibres in flight: the serial row is the reference; one seed of an 11-fibre mat is one sample
    # (±30 %: seed 11's serial mat is 15.6 µm, 4 in flight 22.6), so the statistics are tested over
    # seeds (tests/test_concurrency.py) and here only that the row is there
    fl = by["mat/in-flight"]
    assert fl[0]["error"] == 0.0 and len(fl) == 2 and np.isfinite(fl[1]["error"])
    # the growing step: the same mat in fewer fibre-seconds, the thickness within one mat's noise
    fixed, grown = by["mat/step-growth"]
    assert fixed["error"] == 0.0 and grown["error"] < 0.3 and "×8" in grown["variant"]
    # a curl's step: the reference row is itself, a longer step deposits the same curls in fewer fibre-seconds
    st = by["mat/curly-step"]
    assert len(st) == 3 and st[0]["error"] == 0.0 and np.isfinite(st[2]["error"]) and "(default)" in st[1]["variant"]
    assert st[2]["throughput"] > st[0]["throughput"]
    # dynamic and ballistic dust deposit the same bodies within the contact discretization
    assert all(r["error"] < 0.05 for r in by["dust/modes"])
    # export: finer voxels approach the exact solid fraction; the d/8 mesh encloses the solid volume
    vox = [r["error"] for r in by["export/voxels"]]
    assert vox[-1] < vox[0] and vox[-1] < 0.01
    assert by["export/mesh"][-1]["error"] < 0.02
    # flow: the cylinder-array permeability within 3 % at 4 and 8 voxels of radius
    fl = by["flow/cylinders"]
    assert len(fl) == 2 and all(r["error"] < 0.03 for r in fl) and all(r["throughput"] > 0 for r in fl)


def test_an_interrupted_bench_keeps_the_sections_it_finished(monkeypatch, tmp_path, capsys):
    """Ctrl-C (or a time limit's SIGTERM) half-way: -o holds every finished section's rows, marked incomplete."""
    row = {"case": "mat/crossing", "device": "cpu", "variant": "stand-in", "wall_s": 1.0, "throughput": 1.0,
           "throughput_unit": "bead-steps/s", "error": 0.0, "error_metric": "none"}

    def stopped(*a):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "_crossing_rows", lambda *a: [row])
    monkeypatch.setattr(bench, "_contact_rows", stopped)
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--device", "cpu", "-o", str(out)]) == 130
    doc = json.loads(out.read_text())
    assert doc["complete"] is False and doc["sections_done"] == ["mat/crossing"] and doc["cases"] == [row]
    assert "1 rows of 1 sections kept" in capsys.readouterr().err
    # nothing finished: nothing is written (no empty file posing as a result)
    monkeypatch.setattr(bench, "_crossing_rows", stopped)
    out2 = tmp_path / "none.json"
    assert main(["bench", "--quick", "--device", "cpu", "-o", str(out2)]) == 130 and not out2.exists()
