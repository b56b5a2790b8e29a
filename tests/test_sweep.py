"""Parameter sweeps on a local Dask cluster: the plan, the table, resume, the report."""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import warpfiber as wf
from warpfiber.cli import main
from warpfiber.errors import BadInputError
from warpfiber.report import report
from warpfiber.sweep import parse_vary, plan

from conftest import TINY_MAT

pytest.importorskip("distributed")

BASE = wf.Scene.from_toml(TINY_MAT).with_overrides({"domain.size_um": [30.0, 30.0]})
VARY = {"fibers.diameter_um": [2.5, 3.0], "fibers.basis_weight_gsm": [1.0, 2.0]}


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_plan_grid_zip_seeds_and_errors():
    runs = plan(BASE, VARY, seeds=2)
    assert len(runs) == 8 and len({r.run_id for r in runs}) == 8
    assert {(r.overrides["fibers.diameter_um"], r.overrides["fibers.basis_weight_gsm"], r.seed) for r in runs} == {
        (d, w, s) for d in (2.5, 3.0) for w in (1.0, 2.0) for s in (5, 6)}
    zipped = plan(BASE, VARY, zip_lists=True)
    assert [(r.overrides["fibers.diameter_um"], r.overrides["fibers.basis_weight_gsm"]) for r in zipped] == [
        (2.5, 1.0), (3.0, 2.0)]
    assert len(plan(BASE, {"fibers.diameter_um": [3.0, 3.0]})) == 1  # the same scene runs once
    assert [r.run_id for r in plan(BASE, VARY)] == [r.run_id for r in plan(BASE, VARY)]  # stable ids
    with pytest.raises(BadInputError, match="fibers.diameter_um"):
        plan(BASE, {"fibers.diameter_um": [3.0, -1.0]})
    with pytest.raises(BadInputError, match="one length"):
        plan(BASE, {"fibers.diameter_um": [3.0], "fibers.basis_weight_gsm": [1.0, 2.0]}, zip_lists=True)
    assert parse_vary("fibers.diameter_um=2,3.5") == ("fibers.diameter_um", [2, 3.5])
    assert parse_vary("domain.size_um=[[30,30],[40,40]]") == ("domain.size_um", [[30, 30], [40, 40]])
    assert parse_vary("dust.shape=brick,dandelion") == ("dust.shape", ["brick", "dandelion"])


def test_sweep_2x2_table_resume_and_report(tmp_path):
    out = tmp_path / "sw"
    res = wf.sweep(BASE, VARY, out, n_workers=2, device="cpu")
    assert len(res) == 4 and res.n_failed == 0 and res.n_resumed == 0
    rows = read_csv(out / "sweep.csv")
    assert [r["run"] for r in rows] == [r["run"] for r in res.rows]
    assert list(rows[0])[:5] == ["run", "seed", "fibers.diameter_um", "fibers.basis_weight_gsm", "status"]
    for r in rows:  # each row is its run's result file
        s = wf.load_result(out / "runs" / f"{r['run']}.h5", arrays=False).summary
        assert float(r["thickness_um"]) == pytest.approx(s["thickness_um"], rel=1e-12)
        assert float(r["fiber_diameter_um"]) == float(r["fibers.diameter_um"])
    df = res.to_pandas()  # the README's call: pandas comes with the sweep extra
    assert list(df.columns) == res.columns and len(df) == 4
    assert df["thickness_um"].tolist() == [r["thickness_um"] for r in res.rows]
    by = {(float(r["fibers.diameter_um"]), float(r["fibers.basis_weight_gsm"])): float(r["thickness_um"]) for r in rows}
    assert by[(2.5, 2.0)] > by[(2.5, 1.0)] and by[(3.0, 2.0)] > by[(3.0, 1.0)]  # more fibre, thicker mat
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    again = wf.sweep(BASE, VARY, out, n_workers=2, device="cpu")
    assert again.n_resumed == 4 and {p: p.stat().st_mtime_ns for p in (out / "runs").iterdir()} == mtimes
    # an extended grid runs only the new points; an unreadable result is run again
    bad = out / "runs" / f"{rows[0]['run']}.h5"
    bad.write_bytes(b"truncated")
    more = wf.sweep(BASE, {**VARY, "fibers.diameter_um": [2.5, 3.0, 3.5]}, out, n_workers=2, device="cpu", batch=2)
    status = {r["run"]: r["status"] for r in more.rows}
    assert len(more) == 6 and list(status.values()).count("resumed") == 3 and status[rows[0]["run"]] == "done"
    pytest.importorskip("matplotlib")
    files = report(out)
    index = files[-1]
    assert index.name == "index.html"
    page = index.read_text()
    for p in files[:-1]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.name in page
    assert any(p.name == "thickness_um_vs_fibers_diameter_um.png" for p in files)


def test_interrupted_sweep_resumes(tmp_path):
    """Kill a running `warpfiber sweep` once a result is on disk; the rerun keeps it and does the rest."""
    toml = tmp_path / "base.toml"
    toml.write_text(BASE.to_toml())
    out = tmp_path / "sw"
    env = {**os.environ, "PYTHONPATH": str(Path(wf.__file__).parents[1])}
    cmd = [sys.executable, "-m", "warpfiber", "sweep", str(toml), "--vary", "fibers.basis_weight_gsm=1,1.5,2,2.5",
           "--workers", "1", "--device", "cpu", "-o", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.time()
        while time.time() - t0 < 120 and proc.poll() is None and not list(out.glob("runs/*.h5")):
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done_before = {p.stem for p in (out / "runs").glob("*.h5")}
    assert done_before, "no run finished before the kill"
    res = wf.sweep(BASE, {"fibers.basis_weight_gsm": [1, 1.5, 2, 2.5]}, out, n_workers=1, device="cpu")
    assert res.n_failed == 0 and len(res) == 4
    assert {r["run"] for r in res.rows if r["status"] == "resumed"} == done_before
    for p in (out / "runs").glob("*.h5"):  # a killed save leaves at most a hidden temp file, never a result
        wf.load_result(p, arrays=False)


def test_cli_sweep_bad_input(tmp_path, capsys):
    toml = tmp_path / "base.toml"
    toml.write_text(BASE.to_toml())
    assert main(["sweep", str(toml), "--vary", "fibers.diameter_um=3,-2", "-o", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "fibers.diameter_um" in err and "Traceback" not in err
    assert main(["sweep", str(toml), "--vary", "fibers.nope=1", "-o", str(tmp_path / "s")]) == 2
    assert main(["sweep", str(toml), "-o", str(tmp_path / "s")]) == 2
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "not a sweep folder" in capsys.readouterr().err


def test_failed_run_is_a_row_and_the_rerun_retries_it(tmp_path, capsys):
    """A run that fails inside the simulation gets status 'failed' with its message, the sweep exits
    1, and rerunning the sweep runs that point again (the good one is resumed)."""
    base = wf.load_scene("dust-brick").with_overrides({
        "domain.size_um": [60.0, 60.0], "dust.basis_weight_gsm": 1.0, "dust.mode": "dynamic", "solver.dt_s": 1e-9})
    toml = tmp_path / "d.toml"
    toml.write_text(base.to_toml())
    out = tmp_path / "sw"
    args = ["sweep", str(toml), "--vary", "dust.spring_N_m_kg=1e14,1e20", "--workers", "1", "--device", "cpu",
            "-o", str(out), "--quiet"]
    assert main(args) == 1  # 1e20 at a forced 1e-9 s step is unstable: the error word stops it
    err = capsys.readouterr().err
    assert "failed" in err and ("NaN" in err or "overlapped" in err)
    rows = {float(r["dust.spring_N_m_kg"]): r for r in read_csv(out / "sweep.csv")}
    assert rows[1e14]["status"] == "done" and rows[1e20]["status"] == "failed"
    assert "dynamic dust" in rows[1e20]["error"]
    assert main(args) == 1
    rows = {float(r["dust.spring_N_m_kg"]): r for r in read_csv(out / "sweep.csv")}
    assert rows[1e14]["status"] == "resumed" and rows[1e20]["status"] == "failed"
