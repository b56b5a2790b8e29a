"""Results are never lost and bad input never crashes (issue 22).

A table of bad inputs across every subcommand, each run in-process through ``warpfiber.cli.main``:
the exit status, no traceback, a message naming the offending key or file, and not one file in the
working folder created, changed or removed. Then the collisions that used to destroy data, the lock
(two processes), and a ``kill -9`` loop after which no temporary survives the next run.
"""

import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpfiber as wf
from warpfiber.cli import main
from warpfiber.safety import OutputLock, clean_stale_temps, pid_alive
from warpfiber.scene.schema import TABLES

from conftest import TINY_MAT

DESCRIPTION = "control characters \u0001 \u007f \r and a tab\t must survive"
SWEEP_JSON = {"scene": "", "vary": {"fibers.diameter_um": [3, 4]}, "zip": False, "seeds": 1, "sets": {}, "runs": []}
SWEEP_CSV = "run,seed,fibers.diameter_um,status,thickness_um\na,1,3,done,10.0\nb,1,4,done,11.0\n"


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """A working folder holding every kind of input a user hands the commands."""
    d = tmp_path_factory.mktemp("ws")
    (d / "tiny.toml").write_text(TINY_MAT)
    scene = wf.Scene.from_toml(TINY_MAT, source=str(d / "tiny.toml")).with_overrides(
        {"scene.description": DESCRIPTION, "output.checkpoint_s": 0.0})
    wf.run(scene, device="cpu").save(d / "tiny.h5")
    shutil.copy(d / "tiny.h5", d / "col.xdmf.h5")
    (d / "adir").mkdir()
    (d / "ck.h5.ckpt").mkdir()  # a checkpoint path that is a folder
    (d / "broken.toml").write_text("[scene\nkind = mat\n")
    with h5py.File(d / "notres.h5", "w") as f:
        f["x"] = np.arange(3)
    with h5py.File(d / "noscene.h5", "w") as f:  # looks like a result, lacks /scene's toml
        f.attrs["format"] = "warpfiber-result"
        f.create_group("summary").attrs["kind"] = "mat"
        f.create_group("scene")
    with h5py.File(d / "badtoml.h5", "w") as f:
        f.attrs["format"] = "warpfiber-result"
        f.create_group("summary").attrs["kind"] = "mat"
        f.create_group("scene").attrs["toml"] = "[scene\n"
    for name, text in (("sw", json.dumps(SWEEP_JSON)), ("swbad", "{not json")):
        (d / name).mkdir()
        (d / name / "sweep.json").write_text(text)
        (d / name / "sweep.csv").write_text(SWEEP_CSV)
    return d


def snapshot(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_dir():
            out[rel] = "dir"
        else:
            st = p.stat()
            out[rel] = (st.st_size, st.st_mtime_ns, hashlib.sha1(p.read_bytes()).hexdigest())
    return out


def call(argv) -> int:
    try:
        return main(argv)
    except SystemExit as e:  # argparse
        return int(e.code or 0)


R = ["run", "tiny.toml"]
E = ["export", "tiny.h5"]
F = ["filter", "tiny.h5"]
S = ["sweep", "tiny.toml", "--vary", "fibers.diameter_um=3,4"]
MEDIA = ["filter", "--fiber-diameter-um", "3", "--svf", "0.05", "--thickness-um", "50"]

# (argv, exit status, words the message must contain: the offending key, option or file)
BAD = [
    # run: outputs
    (R + ["-o", "tiny.toml"], 2, ["tiny.toml", "own input"]),
    (R + ["-o", "adir"], 2, ["adir", "folder"]),
    (R + ["-o", "/dev/null"], 2, ["/dev/null", "not a regular file"]),
    (R + ["-o", "/dev/full"], 2, ["/dev/full", "not a regular file"]),
    (R + ["-o", "nodir/x.h5"], 2, ["nodir", "does not exist"]),
    (R + ["-o", "tiny.h5/x.h5"], 2, ["tiny.h5", "not a folder"]),
    (R + ["-o", "ck.h5"], 2, ["ck.h5.ckpt", "checkpoint", "folder"]),
    (R + ["-o", "m.xdmf.h5", "--set", 'output.mesh="m.xdmf"'], 2, ["m.xdmf.h5", "twice"]),
    (R + ["--set", 'output.mesh="m.xyz"'], 2, ["output.mesh", ".xyz"]),
    (R + ["--set", 'output.path="adir"'], 2, ["output.path", "folder"]),
    # run: the scene name is a file name
    (R + ["--set", 'scene.name="../evil"'], 2, ["scene.name", "separator"]),
    (R + ["--set", 'scene.name="a/b"'], 2, ["scene.name", "separator"]),
    (R + ["--set", 'scene.name="x\\u0001y"'], 2, ["scene.name", "control"]),
    (R + ["--set", 'scene.name=".hidden"'], 2, ["scene.name", "dot"]),
    (R + ["--set", 'scene.name="' + "n" * 101 + '"'], 2, ["scene.name", "longer"]),
    # run: numbers, each with a finite range
    (R + ["--set", "domain.size_um=[1e308,1e308]"], 2, ["domain.size_um"]),
    (R + ["--set", "domain.size_um=[inf,100]"], 2, ["domain.size_um"]),
    (R + ["--set", "domain.size_um=[nan,nan]"], 2, ["domain.size_um"]),
    (R + ["--set", "domain.size_um=[0,100]"], 2, ["domain.size_um"]),
    (R + ["--set", "domain.size_um=[-5,100]"], 2, ["domain.size_um"]),
    (R + ["--set", "domain.size_um=[100]"], 2, ["domain.size_um"]),
    (R + ["--set", "domain.size_um=big"], 2, ["domain.size_um"]),
    (R + ["--set", "domain.size_um=[1" + "0" * 400 + ",100]"], 2, ["domain.size_um"]),
    (R + ["--set", "solver.max_settle_time_s=1e308"], 2, ["solver.max_settle_time_s"]),
    (R + ["--set", "solver.max_settle_time_s=inf"], 2, ["solver.max_settle_time_s"]),
    (R + ["--set", "solver.dt_s=-1"], 2, ["solver.dt_s"]),
    (R + ["--set", "solver.dt_s=nan"], 2, ["solver.dt_s"]),
    (R + ["--set", "solver.check_every=0"], 2, ["solver.check_every"]),
    (R + ["--set", "solver.check_every=1000000000000"], 2, ["solver.check_every"]),
    (R + ["--set", "solver.fibers_in_flight=0"], 2, ["solver.fibers_in_flight"]),
    (R + ["--set", "solver.integrator=rk4"], 2, ["solver.integrator"]),
    (R + ["--set", "scene.seed=-1"], 2, ["scene.seed"]),
    (R + ["--set", "scene.seed=1.5"], 2, ["scene.seed"]),
    (R + ["--set", "scene.seed=true"], 2, ["scene.seed"]),
    (R + ["--set", "scene.seed=inf"], 2, ["scene.seed"]),
    (R + ["--set", "scene.seed=" + "9" * 300], 2, ["scene.seed", "300 digits"]),
    (R + ["--set", "fibers.diameter_um=0"], 2, ["fibers.diameter_um"]),
    (R + ["--set", "fibers.diameter_um=1e308"], 2, ["fibers.diameter_um"]),
    (R + ["--set", "fibers.basis_weight_gsm=-1"], 2, ["fibers.basis_weight_gsm"]),
    (R + ["--set", "fibers.velocity_m_s=inf"], 2, ["fibers.velocity_m_s"]),
    (R + ["--set", "fibers.spring_N_m_kg=calibratedd"], 2, ["fibers.spring_N_m_kg"]),
    (R + ["--set", "fibers.shape=wavy"], 2, ["fibers.shape", "curly"]),
    (R + ["--set", "fibers.length_um=1e308"], 2, ["fibers.length_um"]),
    (R + ["--set", "output.checkpoint_s=-1"], 2, ["output.checkpoint_s"]),
    (R + ["--set", "output.checkpoint_s=1e308"], 2, ["output.checkpoint_s"]),
    (R + ["--set", "output.voxel_um=1e308"], 2, ["output.voxel_um"]),
    # run: --set goes through the file's checks
    (R + ["--set", "fibers.curl.R_um=5"], 2, ["fibers.curl", "straight"]),
    (R + ["--set", "fibers.diamter_um=3"], 2, ["fibers.diamter_um", "diameter_um"]),
    (R + ["--set", "foo.bar=1"], 2, ["foo.bar"]),
    (R + ["--set", "fibers.diameter_um"], 2, ["fibers.diameter_um", "key.path=value"]),
    (R + ["--set", "fibers.diameter_um=3", "--set", "fibers.diameter_um=4"], 2, ["fibers.diameter_um", "twice"]),
    (R + ["--set", "spacers.basis_weight_gsm=-1"], 2, ["spacers.basis_weight_gsm"]),
    # run: the scene itself
    (["run", "missing.toml"], 2, ["missing.toml", "no such"]),
    (["run", "adir"], 2, ["adir", "folder"]),
    (["run", "/dev/null"], 2, ["/dev/null", "not a regular file"]),
    (["run", "ps-matt"], 2, ["ps-matt", "ps-mat"]),
    (["run", "broken.toml"], 2, ["broken.toml", "TOML"]),
    (["run", "tiny.h5"], 2, ["tiny.h5", "cannot read"]),
    (R + ["--device", "cuda:9"], 2, ["--device", "cuda:9"]),
    (R + ["--device", "gpu"], 2, ["--device", "gpu"]),
    (["run", "ps-jet", "--set", "jet.max_time_ms=1e308"], 2, ["jet.max_time_ms"]),
    (["run", "ps-jet", "--set", "jet.max_beads=3"], 2, ["jet.max_beads"]),
    (["run", "ps-jet", "--set", "jet.collect_ms=1e308"], 2, ["jet.collect_ms"]),
    (["run", "ps-jet", "--set", "fibers.diameter_um=3"], 2, ["fibers"]),
    (["run", "ps-jet", "--set", "jet.charge_density_C_L=1.0"], 2, ["jet.charge_density_C_L", "40.7×", "charge_check"]),
    (["run", "dust-brick", "--set", "dust.shape=cube"], 2, ["dust.shape"]),
    (["run", "dust-brick", "--set", "dust.legs=4"], 2, ["dust.legs"]),
    (["run", "dust-brick", "--set", "dust.aspect_ratio=1e308"], 2, ["dust.aspect_ratio"]),
    (["run", "pcl-curly-mat", "--set", "fibers.curl.R_um=1e308"], 2, ["fibers.curl.R_um"]),
    # run: [solver] keys belong to their kind (and say where they belong)
    (["run", "dust-brick", "--set", "solver.fibers_in_flight=4"], 2, ["solver.fibers_in_flight", "mat"]),
    (["run", "ps-jet", "--set", "solver.check_every=10"], 2, ["solver.check_every", "mat and dust"]),
    (R + ["--set", "solver.bodies_in_flight=4"], 2, ["solver.bodies_in_flight", "dust"]),
    # info
    (["info", "missing.h5"], 2, ["missing.h5", "no such"]),
    (["info", "adir"], 2, ["adir", "folder"]),
    (["info", "/dev/null"], 2, ["/dev/null", "not a regular file"]),
    (["info", "tiny.toml"], 2, ["tiny.toml", "not an HDF5"]),
    (["info", "notres.h5"], 2, ["notres.h5", "not a warpfiber result"]),
    (["info", "noscene.h5"], 2, ["noscene.h5", "damaged"]),
    (["info", "badtoml.h5"], 2, ["badtoml.h5", "TOML"]),
    # export: outputs
    (E + ["-o", "tiny.h5", "--format", "stl"], 2, ["tiny.h5", "own input"]),
    (["export", "col.xdmf.h5", "-o", "col.xdmf"], 2, ["col.xdmf.h5", "own input"]),
    (E + ["-o", "adir"], 2, ["adir"]),
    (E + ["-o", "adir", "--format", "vti"], 2, ["adir", "folder"]),
    (E + ["-o", "/dev/null", "--format", "vti"], 2, ["/dev/null", "not a regular file"]),
    (E + ["-o", "nodir/a.vti"], 2, ["nodir", "does not exist"]),
    (E + ["-o", "a.xyz"], 2, ["a.xyz", ".xyz"]),
    (E + ["-o", "a.vti", "--format", "foo"], 2, ["--format", "foo"]),
    (E + ["-o", "a.vti", "--units", "km"], 2, ["--units", "km"]),
    (["export", "missing.h5", "-o", "a.vti"], 2, ["missing.h5"]),
    (["export", "tiny.toml", "-o", "a.vti"], 2, ["tiny.toml", "not an HDF5"]),
    (E + ["-o", "a.vti", "--device", "cuda:9"], 2, ["--device"]),
    # export: numbers
    (E + ["-o", "a.vti", "--voxel-um", "inf"], 2, ["--voxel-um"]),
    (E + ["-o", "a.vti", "--voxel-um", "1e-300"], 2, ["--voxel-um"]),
    (E + ["-o", "a.vti", "--voxel-um", "0"], 2, ["--voxel-um"]),
    (E + ["-o", "a.vti", "--voxel-um", "-1"], 2, ["--voxel-um"]),
    (E + ["-o", "a.vti", "--voxel-um", "nan"], 2, ["--voxel-um"]),
    (E + ["-o", "a.vti", "--voxel-um", "1e308"], 2, ["--voxel-um"]),
    (E + ["-o", "a.vti", "--voxel-um", "abc"], 2, ["--voxel-um"]),
    (E + ["-o", "a.vti", "--box-um", "0,0,0,inf,10,10"], 2, ["--box-um", "inf"]),
    (E + ["-o", "a.vti", "--box-um", "0,0,0,1e308,10,10"], 2, ["--box-um", "µm"]),
    (E + ["-o", "a.vti", "--box-um", "1,2,3"], 2, ["--box-um"]),
    (E + ["-o", "a.vti", "--box-um", "a,b,c,d,e,f"], 2, ["--box-um"]),
    (E + ["-o", "a.vti", "--box-um", "0,0,0,-5,10,10"], 2, ["--box-um", "-5"]),
    (E + ["-o", "a.vti", "--slab-mb", "0"], 2, ["--slab-mb"]),
    (E + ["-o", "a.vti", "--slab-mb", "-5"], 2, ["--slab-mb"]),
    (E + ["-o", "a.vti", "--slab-mb", "inf"], 2, ["--slab-mb"]),
    (E + ["-o", "a.vti", "--substrate-um", "nan"], 2, ["--substrate-um"]),
    (E + ["-o", "a.vti", "--substrate-um", "-1"], 2, ["--substrate-um"]),
    # filter
    (F + ["--csv", "tiny.h5"], 2, ["tiny.h5", "own input"]),
    (F + ["--csv", "adir"], 2, ["adir", "folder"]),
    (F + ["--csv", "c.csv", "--plot", "p.xyz"], 2, ["p.xyz", "--plot"]),
    (F + ["--csv", "p.png", "--plot", "p.png"], 2, ["p.png", "twice"]),
    (F + ["--csv", "/dev/full"], 2, ["/dev/full", "not a regular file"]),
    (F + ["--particle-nm", "10:1e308"], 2, ["--particle-nm"]),
    (F + ["--particle-nm", "10:100:1000000000"], 2, ["--particle-nm"]),
    (F + ["--particle-nm", "10:5"], 2, ["--particle-nm"]),
    (F + ["--particle-nm", "abc"], 2, ["--particle-nm"]),
    (F + ["--particle-nm", "0:10"], 2, ["--particle-nm"]),
    (F + ["--particle-nm", "nan,10"], 2, ["--particle-nm"]),
    (F + ["--particle-nm", "10:100:2.5"], 2, ["--particle-nm"]),
    (F + ["--particle-nm=-5,10"], 2, ["--particle-nm", "-5"]),
    (F + ["--velocity-cm-s", "0"], 2, ["--velocity-cm-s"]),
    (F + ["--velocity-cm-s", "inf"], 2, ["--velocity-cm-s"]),
    (F + ["--velocity-cm-s", "-1"], 2, ["--velocity-cm-s"]),
    (F + ["--pressure-drop", "foo"], 2, ["pressure_drop", "foo"]),
    (F + ["--diffusion-guard", "foo"], 2, ["diffusion_guard", "foo"]),
    (F + ["--thickness", "median"], 2, ["thickness", "median"]),
    (F + ["--air-viscosity-Pa-s", "-1"], 2, ["--air-viscosity-Pa-s"]),
    (F + ["--temperature-K", "inf"], 2, ["--temperature-K"]),
    (F + ["--mean-free-path-nm", "0"], 2, ["--mean-free-path-nm"]),
    (F + ["--particle-density-kg-m3", "1e308"], 2, ["--particle-density-kg-m3"]),
    (F + ["--svf", "0.1"], 2, ["not both"]),
    (["filter"], 2, ["result file"]),
    (["filter", "missing.h5"], 2, ["missing.h5"]),
    (["filter", "notres.h5"], 2, ["notres.h5"]),
    (MEDIA[:-2] + ["--thickness-um", "1e308"], 2, ["--thickness-um"]),
    (MEDIA[:3] + ["--svf", "1", "--thickness-um", "50"], 2, ["--svf"]),
    (MEDIA[:3] + ["--svf", "0", "--thickness-um", "50"], 2, ["--svf"]),
    (["filter", "--fiber-diameter-um", "0", "--svf", "0.05", "--thickness-um", "50"], 2, ["--fiber-diameter-um"]),
    # sweep
    (S + ["--workers", "0"], 2, ["--workers"]),
    (S + ["--seeds", "0"], 2, ["--seeds"]),
    (S + ["--seeds", "1e9"], 2, ["--seeds"]),
    (S + ["--batch", "0"], 2, ["--batch"]),
    (S + ["--vary", "fibers.diameter_um=5"], 2, ["fibers.diameter_um", "twice"]),
    (S + ["--set", "fibers.diameter_um=5"], 2, ["fibers.diameter_um", "--set"]),
    (S + ["--set", "fibers.basis_weight_gsm=1", "--set", "fibers.basis_weight_gsm=2"], 2,
     ["fibers.basis_weight_gsm", "twice"]),
    (["sweep", "tiny.toml", "--vary", "fibers.diameter_um"], 2, ["fibers.diameter_um"]),
    (["sweep", "tiny.toml", "--vary", "fibers.diameter_um="], 2, ["fibers.diameter_um"]),
    (["sweep", "tiny.toml", "--vary", "fibers.diameter_um=0,3"], 2, ["fibers.diameter_um"]),
    (["sweep", "tiny.toml"], 2, ["--vary"]),
    (S + ["--device", "cuda:9", "-o", "newsweep"], 2, ["--device"]),
    (S + ["-o", "tiny.toml"], 2, ["tiny.toml", "is a file"]),
    (S + ["-o", "nodir/sw"], 2, ["nodir", "does not exist"]),
    (S + ["--zip", "--vary", "fibers.basis_weight_gsm=1,2,3"], 2, ["--zip"]),
    # report
    (["report", "missing"], 2, ["missing", "not a sweep folder"]),
    (["report", "tiny.h5"], 2, ["tiny.h5", "is a file"]),
    (["report", "swbad"], 2, ["swbad", "damaged"]),
    (["report", "sw", "--keys", "nosuch"], 2, ["--keys", "nosuch"]),
    (["report", "sw", "-o", "tiny.h5"], 2, ["tiny.h5", "is a file"]),
    # bench
    (["bench", "--plot", "p.xyz"], 2, ["p.xyz", "--plot"]),
    (["bench", "-o", "adir"], 2, ["adir", "folder"]),
    (["bench", "-o", "b.png", "--plot", "b.png"], 2, ["b.png", "twice"]),
    (["bench", "--device", "cuda:9"], 2, ["--device"]),
    # the command line itself
    (["frobnicate"], 2, ["frobnicate"]),
    (["run"], 2, ["scene"]),
]


def test_the_table_is_large_enough():
    assert len(BAD) >= 80
    assert {argv[0] for argv, _, _ in BAD} >= {"run", "info", "export", "filter", "sweep", "report", "bench"}


@pytest.mark.parametrize("argv,status,words", BAD, ids=[" ".join(a)[:70] for a, _, _ in BAD])
def test_bad_input(argv, status, words, ws, monkeypatch, capsys):
    if any(a.startswith("/proc") for a in argv) and not Path("/proc").is_dir():
        pytest.skip("no /proc")
    if "/dev/full" in argv and not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    monkeypatch.chdir(ws)
    before = snapshot(ws)
    rc = call(argv)
    out, err = capsys.readouterr()
    assert rc == status, err
    assert "Traceback" not in out + err
    for w in words:
        assert w in err, (w, err)
    assert len(err.strip().splitlines()) == 1, err  # one paragraph
    assert snapshot(ws) == before, "a file was created, changed or removed"


def test_unwritable_folders_fail_before_the_run(ws, monkeypatch, capsys):
    """/proc and /sys refuse new files (and a read-only folder does for a user who is not root)."""
    monkeypatch.chdir(ws)
    for target in ("/proc/x.h5", "/sys/x.h5"):
        if not Path(target).parent.is_dir():
            continue
        t0 = time.perf_counter()
        assert call(["run", "tiny.toml", "-o", target]) == 2
        err = capsys.readouterr().err
        assert "cannot write in the folder" in err and target in err
        assert time.perf_counter() - t0 < 10  # before the simulation, not after it


def test_every_scene_number_has_a_finite_range():
    for t, keys in TABLES.items():
        for k, spec in keys.items():
            if spec.type in (float, int, "vec2"):
                assert spec.lo is not None and spec.hi is not None, f"{t}.{k}"
                assert np.isfinite(spec.lo) and np.isfinite(spec.hi), f"{t}.{k}"


def test_strings_in_a_result_round_trip(ws):
    res = wf.load_result(ws / "tiny.h5", arrays=False)
    assert res.scene["scene"]["description"] == DESCRIPTION
    # and a lone surrogate, which no file can hold, is refused up front
    with pytest.raises(wf.BadInputError, match="scene.description"):
        res.scene.with_overrides({"scene.description": "a\ud800b"})


def test_set_is_checked_as_the_file_is(tmp_path):
    straight = wf.load_scene("ps-mat")
    curly = wf.load_scene("pcl-curly-mat")
    (tmp_path / "s.toml").write_text(straight.to_toml() + "[fibers.curl]\nR_um = 5.0\n")
    with pytest.raises(wf.BadInputError, match="fibers.curl") as in_file:
        wf.load_scene(tmp_path / "s.toml")
    with pytest.raises(wf.BadInputError, match="fibers.curl") as in_set:
        straight.with_overrides(["fibers.curl.R_um=5"])
    assert in_file.value.message == in_set.value.message
    # changing the shape drops the base scene's own curl table, and back again fills the defaults
    assert "fibers.curl" not in curly.with_overrides(["fibers.shape=straight"])
    back = curly.with_overrides(["fibers.shape=straight"]).with_overrides(["fibers.shape=curly"])
    assert back["fibers.curl"]["R_um"] == TABLES["fibers.curl"]["R_um"].default
    with pytest.raises(wf.BadInputError, match="fibers.curl"):  # a curl key set with a straight shape
        curly.with_overrides(["fibers.shape=straight", "fibers.curl.R_um=5"])


def test_xdmf_export_of_a_result_keeps_the_result(ws, tmp_path, monkeypatch, capsys):
    """`warpfiber export ps.h5 -o ps.xdmf` (docs/export.md) used to truncate ps.h5 (its sidecar)."""
    shutil.copy(ws / "tiny.h5", tmp_path / "ps.h5")
    monkeypatch.chdir(tmp_path)
    digest = hashlib.sha1((tmp_path / "ps.h5").read_bytes()).hexdigest()
    assert call(["export", "ps.h5", "-o", "ps.xdmf", "--quiet"]) == 0
    capsys.readouterr()
    assert hashlib.sha1((tmp_path / "ps.h5").read_bytes()).hexdigest() == digest
    assert wf.load_result("ps.h5").summary["n_fibers"] > 0
    assert "ps.xdmf.h5:/solid" in (tmp_path / "ps.xdmf").read_text()
    with h5py.File(tmp_path / "ps.xdmf.h5") as f:
        assert f["solid"][()].any()
    assert not list(tmp_path.glob(".*")), "no lock or temporary is left"


def test_an_internal_error_is_one_line_and_a_saved_log(ws, tmp_path, monkeypatch, capsys):
    import warpfiber.results as results

    def broken(*a, **kw):
        raise ValueError("a bug deep inside")

    monkeypatch.setattr(results.Result, "summary_json", broken)
    monkeypatch.setenv("WARPFIBER_LOG_DIR", str(tmp_path / "logs"))
    monkeypatch.chdir(ws)
    assert call(["info", "tiny.h5", "--json"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error: ValueError: a bug deep inside" in err
    logs = list((tmp_path / "logs").glob("warpfiber-info-*.log"))
    assert len(logs) == 1 and "Traceback" in logs[0].read_text() and "a bug deep inside" in logs[0].read_text()
    assert str(logs[0]) in err
    with pytest.raises(ValueError):  # --debug shows it
        main(["--debug", "info", "tiny.h5", "--json"])


# ---------------------------------------------------------------- one writer per output

HOLDER = textwrap.dedent("""
    import sys, time
    from warpfiber.safety import OutputLock
    lock = OutputLock(sys.argv[1], command="holder").acquire()
    print("locked", flush=True)
    time.sleep(120)
""")


def _start(code, *args):
    p = subprocess.Popen([sys.executable, "-c", code, *map(str, args)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() in ("locked", "ready")
    return p


def test_a_second_writer_is_refused_and_a_stale_lock_taken_over(ws, tmp_path, monkeypatch, capsys):
    shutil.copy(ws / "tiny.toml", tmp_path / "tiny.toml")
    monkeypatch.chdir(tmp_path)
    holder = _start(HOLDER, tmp_path / "out.h5")
    try:
        before = snapshot(tmp_path)
        assert call(["run", "tiny.toml", "-o", "out.h5", "--set", "scene.seed=9", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"pid {holder.pid}" in err and "holder" in err and "out.h5" in err
        assert snapshot(tmp_path) == before
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    lock_file = tmp_path / ".out.h5.lock"
    assert lock_file.exists()  # kill -9 leaves the file; the kernel dropped the lock itself
    with OutputLock(tmp_path / "out.h5") as lock:
        assert lock.took_over["pid"] == holder.pid
    assert "no longer running" in capsys.readouterr().err
    assert not lock_file.exists()
    # and a real run now goes through, leaving only its result
    assert call(["run", "tiny.toml", "-o", "out.h5", "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.h5", "tiny.toml"]


WRITER = textwrap.dedent("""
    import sys, time
    from warpfiber.results import atomic_write_via
    from warpfiber.safety import OutputLock
    target = sys.argv[1]
    OutputLock(target, command="writer").acquire()
    print("ready", flush=True)
    def slow(tmp):
        with open(tmp, "wb") as f:
            for _ in range(40):
                f.write(b"x" * 50000)
                f.flush()
                time.sleep(0.005)
    while True:
        atomic_write_via(target + ".ckpt", slow)   # a checkpoint, as a long run writes them
        atomic_write_via(target, slow)
""")


def test_kill_9_leaves_nothing_the_next_run_does_not_clear(ws, tmp_path, monkeypatch, capsys):
    shutil.copy(ws / "tiny.toml", tmp_path / "tiny.toml")
    monkeypatch.chdir(tmp_path)
    rng = random.Random(22)
    orphans = 0
    for _ in range(8):
        p = _start(WRITER, tmp_path / "out.h5")
        time.sleep(rng.uniform(0.05, 0.6))
        p.send_signal(signal.SIGKILL)
        p.wait()
        orphans += len(list(tmp_path.glob(".out.h5.*.tmp")))
    assert orphans > 0  # the loop did kill writers mid-write
    # a real run killed mid-run too (checkpoints at every fibre)
    run = subprocess.Popen([sys.executable, "-m", "warpfiber", "run", "tiny.toml", "-o", "out.h5", "--quiet",
                            "--set", "output.checkpoint_s=0", "--set", "fibers.basis_weight_gsm=20",
                            "--device", "cpu"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(rng.uniform(2.0, 3.0))
    run.send_signal(signal.SIGKILL)
    run.wait()
    # the next run on the same output clears every stale temporary and its lock, and leaves its result
    assert call(["run", "tiny.toml", "-o", "out.h5", "--quiet", "--device", "cpu"]) == 0
    capsys.readouterr()
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["out.h5", "tiny.toml"], left


def test_a_live_writers_temporaries_are_not_touched(tmp_path):
    p = _start(WRITER, tmp_path / "out.h5")
    try:
        time.sleep(0.3)
        live = set(tmp_path.glob(".out.h5.*.tmp"))
        assert live and pid_alive(p.pid)
        (tmp_path / f".out.h5.{2**22 + 12345}.abcdefgh.tmp").write_text("stale")  # a pid no process has
        removed = clean_stale_temps(tmp_path / "out.h5")
        assert [r.name for r in removed] == [f".out.h5.{2**22 + 12345}.abcdefgh.tmp"]
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()


def test_sigterm_keeps_the_checkpoint_and_leaves_no_temporary(ws, tmp_path):
    """A batch scheduler's preemption (SIGTERM) is handled as Ctrl-C: exit 130, checkpoint kept, no
    lock or temporary left, and --resume finishes the run."""
    shutil.copy(ws / "tiny.toml", tmp_path / "tiny.toml")
    cmd = [sys.executable, "-m", "warpfiber", "run", "tiny.toml", "-o", "out.h5", "--quiet", "--device", "cpu",
           "--set", "output.checkpoint_s=0", "--set", "fibers.basis_weight_gsm=20"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (tmp_path / "out.h5.ckpt").exists() and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.h5.ckpt", "tiny.toml"]
    done = subprocess.run(cmd + ["--resume"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.h5", "tiny.toml"]


def test_unreachable_scheduler_leaves_no_sweep_folder(ws, monkeypatch, capsys):
    import distributed

    def refuse(*a, **kw):
        raise OSError("Timed out trying to connect")

    monkeypatch.setattr(distributed, "Client", refuse)
    monkeypatch.chdir(ws)
    before = snapshot(ws)
    assert call(S + ["--scheduler", "tcp://127.0.0.1:9", "-o", "newsweep"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert snapshot(ws) == before
