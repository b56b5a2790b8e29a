"""Command line exit codes and messages, HDF5 round trip, atomic writes, reproducibility."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpfiber as wf
from warpfiber.cli import main

from conftest import TINY_MAT

TINY = TINY_MAT


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "warpfiber", *args], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(Path(wf.__file__).parents[1])})


def test_run_json_info_roundtrip(tiny, tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert main(["run", str(tiny), "-o", str(out), "--device", "cpu", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("kind", "scene", "seed", "device", "warpfiber_version", "wall_s", "steps", "thickness_um", "svf",
                "porosity", "dimensionless_thickness", "basis_weight_gsm", "n_fibers", "n_spacers",
                "n_particles", "n_beads", "max_overlap_frac"):
        assert key in summary, key
    assert summary["device"] == "cpu" and summary["seed"] == 5
    assert main(["info", str(out), "--json"]) == 0
    again = json.loads(capsys.readouterr().out.strip())
    assert again == summary
    res = wf.load_result(out)
    assert res.scene == wf.load_scene(tiny)
    with h5py.File(out) as f:
        assert f["beads/position_m"].shape == (summary["n_beads"], 3)
        off = f["fibers/offsets"][()]
        assert off[0] == 0 and off[-1] == summary["n_beads"] and len(off) == summary["n_fibers"] + 1
        assert f["summary"].attrs["warpfiber_version"] == wf.__version__
        assert "toml" in f["scene"].attrs


def test_exit_codes_and_messages(tiny, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("diameter_um = 3.0", "diameter_um = -1"))
    assert main(["run", str(bad), "--device", "cpu", "-o", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "[fibers.diameter_um]" in err and "> 0" in err and "Traceback" not in err
    assert not (tmp_path / "x.h5").exists()
    assert main(["run", str(tiny), "--set", "fibers.nope=1", "-o", str(tmp_path / "x.h5")]) == 2
    assert "fibers.nope" in capsys.readouterr().err
    assert main(["run", str(tiny), "--device", "cuda:7", "-o", str(tmp_path / "x.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["run", str(tiny), "--device", "tpu", "-o", str(tmp_path / "x.h5")]) == 2
    assert main(["run", str(tiny), "-o", str(tmp_path / "no_dir" / "x.h5")]) == 2
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    not_h5 = tmp_path / "plain.h5"
    not_h5.write_text("hello")
    assert main(["info", str(not_h5)]) == 2
    assert "not an HDF5 file" in capsys.readouterr().err
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    assert main(["info", str(other)]) == 2
    assert "not a warpfiber result" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "x.h5"), "-o", str(tmp_path / "x.stl")]) == 2
    assert "no such result file" in capsys.readouterr().err
    jet = tmp_path / "jet.toml"
    jet.write_text("[scene]\nkind = 'jet'\n[jet]\nviscosity_Pa_s = 'thick'\n")
    assert main(["run", str(jet), "-o", str(tmp_path / "d.h5")]) == 2
    assert "jet.viscosity_Pa_s" in capsys.readouterr().err
    assert not (tmp_path / "d.h5").exists()


def test_subprocess_cli_has_no_traceback(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[scene\n")
    r = run_cli("run", str(p))
    assert r.returncode == 2 and "broken.toml" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("scenes")
    assert r.returncode == 0 and "ps-mat" in r.stdout


def test_subprocess_json_is_the_only_stdout(tiny, tmp_path):
    r = run_cli("run", str(tiny), "-o", str(tmp_path / "r.h5"), "--device", "cpu", "--quiet", "--json")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["n_fibers"] >= 1


def test_atomic_write_failure_leaves_nothing(tmp_path, monkeypatch):
    sc = wf.Scene.from_toml(TINY)
    res = wf.Result({"kind": "mat"}, sc, {"beads/position_m": np.zeros((3, 3)), "bad": object()})
    out = tmp_path / "r.h5"
    with pytest.raises(Exception):
        res.save(out)  # object arrays cannot be written: fails half-way through the file
    assert list(tmp_path.iterdir()) == []


def test_killed_mid_write_leaves_no_result(tmp_path, tiny):
    """A process SIGKILLed while writing leaves no file under the requested name."""
    out = tmp_path / "r.h5"
    code = textwrap.dedent(f"""
        import os, signal, numpy as np, h5py
        import warpfiber as wf
        real = h5py.Group.create_dataset
        def dying(self, name, *a, **k):
            if name == "second":
                os.kill(os.getpid(), signal.SIGKILL)
            return real(self, name, *a, **k)
        h5py.Group.create_dataset = dying
        sc = wf.load_scene({str(tiny)!r})
        wf.Result({{"kind": "mat"}}, sc, {{"first": np.zeros(10), "second": np.zeros(10)}}).save({str(out)!r})
    """)
    r = subprocess.run([sys.executable, "-c", code], env={**os.environ,
                       "PYTHONPATH": str(Path(wf.__file__).parents[1])})
    assert r.returncode == -9
    assert not out.exists()


def test_same_seed_same_result_on_cpu(tiny):
    sc = wf.load_scene(tiny)
    a = wf.run(sc, device="cpu")
    b = wf.run(sc, device="cpu")
    assert np.array_equal(a["beads/position_m"], b["beads/position_m"])
    c = wf.run(sc.with_overrides({"scene.seed": 6}), device="cpu")
    assert not np.array_equal(a["beads/position_m"], c["beads/position_m"])
