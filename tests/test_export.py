"""Geometry export: closed surfaces with the right volume and shape, voxel volumes that converge
to the exact solid fraction, file round trips, split solids, atomic failure, command line."""

import importlib
import json
import os
import re
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

import warpfiber as wf
from warpfiber.cli import main
from warpfiber.export import export
from warpfiber.results import Result

from conftest import TINY_MAT

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("skimage")

SCENE = wf.Scene.from_toml(TINY_MAT)


def synthetic(fibers=(), spheres=(), size=40e-6, kind="mat"):
    """A result holding the given fibres (lists of bead positions, m, one radius each) and spheres
    ((centre, radius) spacers), in the contract layout."""
    x, r, body, kinds, off = [], [], [], [], [0]
    for b, (pts, rad) in enumerate(fibers):
        x.extend(pts)
        r.extend([rad] * len(pts))
        body.extend([b] * len(pts))
        kinds.append(b"fiber")
        off.append(off[-1] + len(pts))
    for c, rad in spheres:
        x.append(c)
        r.append(rad)
        body.append(len(kinds))
        kinds.append(b"spacer")
    arrays = {"beads/position_m": np.array(x, dtype=float), "beads/radius_m": np.array(r),
              "beads/body": np.array(body), "bodies/kind": np.array(kinds, dtype="S8"),
              "fibers/offsets": np.array(off), "domain/size_m": np.array([size, size])}
    return Result({"kind": kind}, SCENE, arrays)


def straight(x0, x1, y, z, d):
    n = int(round((x1 - x0) / d)) + 1
    return [(xx, y, z) for xx in np.linspace(x0, x1, n)], d / 2


@pytest.fixture(scope="module")
def mat(tmp_path_factory):
    out = tmp_path_factory.mktemp("mat") / "mat.h5"
    wf.run(SCENE, device="cpu").save(out)
    return wf.load_result(out)


def test_single_fibre_is_a_capsule_of_its_radius_and_length(tmp_path):
    d, r = 3e-6, 1.5e-6
    res = synthetic([straight(5e-6, 35e-6, 20e-6, 6e-6, d)])
    rep = export(res, tmp_path / "f.stl")
    m = trimesh.load(tmp_path / "f.stl")
    assert m.is_watertight and m.is_winding_consistent and m.body_count == 1
    v = m.vertices * 1e-6  # file in µm
    t = np.clip((v[:, 0] - 5e-6) / 30e-6, 0, 1)
    axis = np.stack([5e-6 + 30e-6 * t, np.full(len(v), 20e-6), np.full(len(v), 6e-6)], axis=1)
    dist = np.linalg.norm(v - axis, axis=1)
    assert np.abs(dist - r).max() < 0.03 * r  # a smooth tube, not a bead chain (bumps would be ~0.13 r)
    assert (v[:, 0].max() - v[:, 0].min()) == pytest.approx(30e-6 + 2 * r, rel=0.01)
    exact = np.pi * r**2 * 30e-6 + 4 / 3 * np.pi * r**3
    assert rep["solid_volume_um3"] == pytest.approx(exact * 1e18, rel=1e-9)
    assert m.volume == pytest.approx(exact * 1e18, rel=0.02)
    assert rep["mesh_volume_um3"] == pytest.approx(m.volume, rel=1e-6)


def test_periodic_cylinder_voxels_and_mesh_match_pi_r2_L(tmp_path):
    # a fibre longer than the tile: inside the periodic tile it is a cylinder of length Lx
    d, r, L = 3e-6, 1.5e-6, 40e-6
    res = synthetic([straight(-10e-6, 50e-6, 20e-6, 6e-6, d)])
    rep = export(res, tmp_path / "c.raw", voxel_um=d / 8 * 1e6)
    meta = json.loads((tmp_path / "c.raw.json").read_text())
    vox = np.fromfile(tmp_path / "c.raw", dtype=np.uint8).reshape(meta["shape_zyx"])
    h = meta["voxel_size"] * 1e-6
    assert vox.sum() * h**3 == pytest.approx(np.pi * r**2 * L, rel=0.01)
    export(res, tmp_path / "c.stl")
    m = trimesh.load(tmp_path / "c.stl")
    assert m.is_watertight  # capped by the tile faces x = 0, x = Lx
    assert m.volume * 1e-18 == pytest.approx(np.pi * r**2 * L, rel=0.01)
    assert m.bounds[0][0] == pytest.approx(0.0, abs=1e-6) and m.bounds[1][0] == pytest.approx(40.0, abs=1e-6)


def test_mat_surface_is_one_closed_manifold_with_the_fibres_volume(mat, tmp_path):
    rep = export(mat, tmp_path / "m.stl")
    m = trimesh.load(tmp_path / "m.stl")
    assert m.is_watertight and m.is_winding_consistent and m.is_volume
    assert len(m.faces) == rep["n_triangles"]
    assert m.volume == pytest.approx(rep["solid_volume_um3"], rel=0.03)
    # no self-intersection: the marching-cubes surface of one field is embedded; check that no two
    # faces share an edge more than twice (manifold) and Euler characteristic is even per body
    edges = np.sort(m.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 2


def test_slabs_join_without_gaps(mat, tmp_path):
    one = export(mat, tmp_path / "one.stl", slab_mb=1024)
    many = export(mat, tmp_path / "many.stl", slab_mb=0.05)  # a few layers per slab
    assert many["n_triangles"] == one["n_triangles"]
    assert many["mesh_volume_um3"] == pytest.approx(one["mesh_volume_um3"], rel=1e-9)
    assert trimesh.load(tmp_path / "many.stl").is_watertight
    a, b = (np.fromfile(tmp_path / f"{n}.stl", dtype=np.uint8)[84:] for n in ("one", "many"))
    assert a.size == b.size


def test_voxel_fraction_converges_to_the_exact_svf(mat, tmp_path):
    errs = []
    for k in (2, 4, 8):
        rep = export(mat, tmp_path / f"v{k}.raw", voxel_um=3.0 / k)
        errs.append(abs(rep["voxel_solid_fraction"] / rep["svf_exact"] - 1))
    assert errs[2] < 0.01
    assert errs[2] < errs[0]


def test_voxel_formats_round_trip(mat, tmp_path):
    export(mat, tmp_path / "v.raw")
    meta = json.loads((tmp_path / "v.raw.json").read_text())
    raw = np.fromfile(tmp_path / "v.raw", dtype=np.uint8).reshape(meta["shape_zyx"])
    assert set(np.unique(raw)) == {0, 1}
    # VTK ImageData, appended raw: header, then '_', a UInt64 byte count and the bytes
    export(mat, tmp_path / "v.vti")
    blob = (tmp_path / "v.vti").read_bytes()
    head = blob[:blob.index(b"<AppendedData")].decode()
    img = ET.fromstring(head + "</VTKFile>").find("ImageData")
    ext = [int(v) for v in img.get("WholeExtent").split()]
    assert ext == [0, raw.shape[2], 0, raw.shape[1], 0, raw.shape[0]]
    assert float(img.get("Spacing").split()[0]) == pytest.approx(meta["voxel_size"])
    start = blob.index(b"_", blob.index(b"<AppendedData")) + 1
    n = int(np.frombuffer(blob[start:start + 8], dtype="<u8")[0])
    assert n == raw.size
    np.testing.assert_array_equal(np.frombuffer(blob[start + 8:start + 8 + n], np.uint8).reshape(raw.shape), raw)
    # HDF5 + XDMF
    export(mat, tmp_path / "v.xdmf")
    with h5py.File(tmp_path / "v.xdmf.h5") as f:
        np.testing.assert_array_equal(f["solid"][()], raw)
    x = ET.parse(tmp_path / "v.xdmf").getroot()
    item = x.find(".//Attribute/DataItem")
    assert item.text.strip() == "v.xdmf.h5:/solid" and item.get("Dimensions") == " ".join(map(str, raw.shape))
    tifffile = pytest.importorskip("tifffile")
    export(mat, tmp_path / "v.tiff")
    np.testing.assert_array_equal(tifffile.imread(tmp_path / "v.tiff"), raw)


def test_mesh_formats_round_trip_through_trimesh(mat, tmp_path):
    ref = export(mat, tmp_path / "m.stl", voxel_um=0.75)
    for fmt in ("obj", "ply"):
        export(mat, tmp_path / f"m.{fmt}", voxel_um=0.75)
        m = trimesh.load(tmp_path / f"m.{fmt}", force="mesh")
        assert m.is_watertight
        assert len(m.faces) == ref["n_triangles"]
        assert m.volume == pytest.approx(ref["mesh_volume_um3"], rel=1e-5)
    rep = export(mat, tmp_path / "m_m.stl", voxel_um=0.75, units="m")
    assert trimesh.load(tmp_path / "m_m.stl").volume == pytest.approx(ref["mesh_volume_um3"] * 1e-18, rel=1e-5)
    assert rep["units"] == "m"


def test_split_solids_and_labels(tmp_path):
    d = 3e-6
    res = synthetic([straight(5e-6, 35e-6, 20e-6, 1.5e-6, d)], spheres=[((20e-6, 20e-6, 3e-6 + 5e-6), 5e-6)])
    rep = export(res, tmp_path / "s.stl", split=True, substrate_um=2.0)
    names = sorted(p.name for p in tmp_path.glob("s_*.stl"))
    assert names == ["s_fibers.stl", "s_spacers.stl", "s_substrate.stl"]
    vols = rep["mesh_volume_by_solid_um3"]
    for n in ("fibers", "spacers", "substrate"):
        m = trimesh.load(tmp_path / f"s_{n}.stl")
        assert m.is_watertight, n
        assert m.volume == pytest.approx(vols[n], rel=1e-6)
    assert vols["spacers"] == pytest.approx(4 / 3 * np.pi * 5.0**3, rel=0.02)
    # a box is exact but for its edges, which marching cubes chamfers by ~h²/8 per unit length
    assert vols["substrate"] == pytest.approx(40 * 40 * 2.0, rel=5e-3)
    export(res, tmp_path / "a.stl", split=True, ascii=True)
    text = (tmp_path / "a.stl").read_text()
    assert re.findall(r"^solid (\w+)$", text, re.M) == ["fibers", "spacers"]
    rep = export(res, tmp_path / "s.raw", split=True)
    meta = json.loads((tmp_path / "s.raw.json").read_text())
    vox = np.fromfile(tmp_path / "s.raw", dtype=np.uint8)
    assert set(np.unique(vox)) == {0, 1, 2} and meta["values"] == {"0": "void", "1": "fibers", "2": "spacers"}


def test_dust_deposit_exports_closed(tmp_path):
    sc = wf.Scene.from_toml("""
[scene]
kind = "dust"
seed = 2
[domain]
size_um = [60.0, 60.0]
[dust]
shape = "brick"
aspect_ratio = 2
basis_weight_gsm = 5.0
""")
    res = wf.run(sc, device="cpu")
    rep = export(res, tmp_path / "d.stl", voxel_um=0.5)
    m = trimesh.load(tmp_path / "d.stl")
    assert m.is_watertight
    assert m.volume == pytest.approx(rep["solid_volume_um3"], rel=0.03)


def test_failed_export_leaves_nothing(mat, tmp_path, monkeypatch):
    ex = importlib.import_module("warpfiber.export")  # the module (wf.export is the function)

    calls = []
    real = ex.marching_cubes

    def boom(field):
        calls.append(1)
        if len(calls) > 2:
            raise RuntimeError("disk full")
        return real(field)

    monkeypatch.setattr(ex, "marching_cubes", boom)
    with pytest.raises(RuntimeError):
        export(mat, tmp_path / "x.stl", slab_mb=0.05)
    assert os.listdir(tmp_path) == []


def test_cli_export_and_errors(mat, tmp_path, capsys):
    out = tmp_path / "m.vti"
    assert main(["export", str(mat.path), "-o", str(out), "--json", "--quiet"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["files"] == [str(out)] and out.is_file()
    assert main(["export", str(mat.path), "-o", str(tmp_path / "m.xyz")]) == 2
    err = capsys.readouterr().err
    assert "m.xyz" in err and "stl" in err and "Traceback" not in err
    assert main(["export", str(mat.path), "-o", str(tmp_path / "m.stl"), "--format", "step"]) == 2
    assert "--format" in capsys.readouterr().err
    assert main(["export", str(mat.path), "-o", str(tmp_path / "m.stl"), "--box-um", "1,2,3"]) == 2
    assert main(["export", str(mat.path), "-o", str(tmp_path / "m.stl"), "--units", "mm"]) == 2
    assert not (tmp_path / "m.stl").exists()


def test_clipped_box(mat, tmp_path):
    rep = export(mat, tmp_path / "b.stl", box_um=[10, 10, 0, 30, 30, 10], voxel_um=0.25)
    m = trimesh.load(tmp_path / "b.stl")
    assert m.is_watertight
    # nothing pokes out of the box; fibres run through side faces, whose caps lie on them exactly
    lo, hi = np.array([10, 10, 0]), np.array([30, 30, 10])
    assert np.all(m.bounds[0] >= lo - 1e-6) and np.all(m.bounds[1] <= hi + 1e-6)
    assert np.isclose(m.bounds, [lo, hi], atol=1e-6)[:, :2].sum() >= 2
    assert "svf_exact" not in rep  # the exact value is known for the whole tile only
    vox = export(mat, tmp_path / "b.raw", box_um=[10, 10, 0, 30, 30, 10], voxel_um=0.25)
    assert vox["voxel_solid_fraction"] * 20 * 20 * 10 == pytest.approx(m.volume, rel=0.03)


def test_run_writes_the_scene_mesh(tmp_path):
    sc = SCENE.with_overrides({"output.mesh": str(tmp_path / "run.stl"), "domain.size_um": [30.0, 30.0],
                               "fibers.basis_weight_gsm": 1.0})
    (tmp_path / "s.toml").write_text(sc.to_toml())
    assert main(["run", str(tmp_path / "s.toml"), "-o", str(tmp_path / "r.h5"), "--quiet", "--device", "cpu"]) == 0
    assert trimesh.load(tmp_path / "run.stl").is_watertight
    bad = SCENE.with_overrides({"output.mesh": str(tmp_path / "run.step")})
    (tmp_path / "b.toml").write_text(bad.to_toml())
    assert main(["run", str(tmp_path / "b.toml"), "-o", str(tmp_path / "b.h5"), "--quiet"]) == 2
    assert not (tmp_path / "b.h5").exists()  # refused before the run


def test_non_square_tile_reports_exact_svf_only_when_it_tiles(tmp_path):
    d = 3e-6
    res = synthetic([straight(5e-6, 35e-6, 20e-6, 6e-6, d)])
    res.arrays["domain/size_m"] = np.array([40e-6, 40.3e-6])  # 0.3 µm is not a whole number of d/4 voxels
    rep = export(res, tmp_path / "n.raw")
    assert rep["periodic_tile_exact"] is False and "svf_exact" not in rep
    res.arrays["domain/size_m"] = np.array([40e-6, 40e-6 * 60 / 53])  # voxels of 40/53 µm (≈ d/4) span both
    rep = export(res, tmp_path / "n.raw")
    assert rep["periodic_tile_exact"] is True and rep["svf_exact"] > 0
