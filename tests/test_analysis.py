"""Pore analysis (issue 29): local thickness and the bubble point against closed forms and a brute-force
oracle, voxel images read back from every format export writes (and zlib/base64 VTI as ParaView writes
them), ``wf.analyze`` and ``warpfiber analyze`` on a mat, and the sweep's filter and analysis columns."""

import base64
import json
import math
import zlib

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.analysis.pores import bubble_point_radius, local_thickness, periodic_edt
from warpfiber.cli import main
from warpfiber.errors import BadInputError
from warpfiber.voxels import VoxelImage, from_result, read_image

from conftest import TINY_MAT

pytest.importorskip("scipy")


def cylinders_along_z(s, R, nz=4):
    """One cylinder of radius R (voxels) per s × s periodic cell, axis along z, at the cell corner."""
    i = np.arange(s) + 0.5
    X, Y = np.meshgrid(i, i, indexing="xy")
    d = np.hypot(np.minimum(X, s - X), np.minimum(Y, s - Y))
    return np.repeat((d <= R)[None], nz, axis=0)


def cylinders_along_x(s, R, layers=3, nx=4):
    """Cylinders along x on a square array in (y, z), period s, ``layers`` rows stacked in z."""
    i, k = np.arange(s) + 0.5, np.arange(layers * s) + 0.5
    Y, Z = np.meshgrid(i, k, indexing="xy")
    d = np.hypot(np.minimum(Y, s - Y), np.minimum(Z % s, s - Z % s))
    return np.repeat((d <= R)[:, :, None], nx, axis=2)


@pytest.mark.parametrize("s,R", [(41, 8), (33, 4)])
def test_cylinder_arrays_against_the_inscribed_sphere(s, R):
    # along z: the largest sphere sits at the cell centre, radius s/√2 − R (odd s: a voxel centre there)
    D, r, dr = local_thickness(~cylinders_along_z(s, R), dr=0.25)
    exact = 2 * (s / math.sqrt(2) - R)
    assert abs(D.max() - exact) <= 1.0 + 2 * dr  # the voxel grid's own ±½ voxel in radius, plus the step
    # ... and passes straight through: the bubble point is the same sphere
    assert abs(2 * bubble_point_radius(r) - exact) <= 1.0 + 2 * dr
    # across x: the narrowest passage from bottom to top is the gap s − 2R between neighbouring cylinders
    D, r, dr = local_thickness(~cylinders_along_x(s, R), dr=0.25)
    assert abs(2 * bubble_point_radius(r, dr) - (s - 2 * R)) <= 1.0 + 2 * dr
    assert 2 * bubble_point_radius(r, dr) < D.max() - 5  # the constriction, not the widest pore


def test_simple_cubic_spheres_periodic_in_z():
    s, R = 25, 6
    g = np.arange(s) + 0.5
    Z, Y, X = np.meshgrid(g, g, g, indexing="ij")
    m = lambda a: np.minimum(a, s - a)  # noqa: E731
    solid = np.sqrt(m(X) ** 2 + m(Y) ** 2 + m(Z) ** 2) <= R
    D, r, dr = local_thickness(~solid, periodic_z=True, dr=0.25)
    assert abs(D.max() - 2 * (math.sqrt(3) * s / 2 - R)) <= 1.0 + 2 * dr  # the body-centre hole
    # periodic: a shifted image gives the shifted answer
    D2, _, _ = local_thickness(np.roll(~solid, (5, -7, 11), axis=(0, 1, 2)), periodic_z=True, dr=0.25)
    assert np.array_equal(D2, np.roll(D, (5, -7, 11), axis=(0, 1, 2)))


def test_local_thickness_matches_the_brute_force_definition():
    rng = np.random.default_rng(3)
    solid = rng.random((8, 11, 13)) < 0.12
    void = ~solid
    D, r, dr = local_thickness(void, dr=0.05)
    # D(x) = max 2 r(c) over void centres c with |x − c| ≤ r(c), periodic in x and y, open in z
    c = np.argwhere(void)
    rc = r[void]
    brute, slack = np.zeros_like(D), np.zeros_like(D)  # slack: spheres may reach dr beyond their radius
    shape = np.array(void.shape)
    for x in c:
        d = np.abs(c - x).astype(float)
        d[:, 1:] = np.minimum(d[:, 1:], shape[1:] - d[:, 1:])
        dist = np.sqrt((d ** 2).sum(1))
        brute[tuple(x)] = 2 * rc[dist <= rc + 1e-6].max()
        slack[tuple(x)] = 2 * rc[dist <= rc + dr + 1e-6].max()
    assert np.all(D[void] >= brute[void] - 2 * dr - 1e-5)
    assert np.all(D[void] <= slack[void] + 1e-5)
    assert np.mean(np.abs(D[void] - brute[void])) < 0.1  # and mostly on the definition itself
    # and the distance itself against a brute-force periodic one
    e = periodic_edt(void)
    s = np.argwhere(solid)
    for x in c[::7]:
        d = np.abs(s - x).astype(float)
        d[:, 1:] = np.minimum(d[:, 1:], shape[1:] - d[:, 1:])
        assert e[tuple(x)] == pytest.approx(np.sqrt((d ** 2).sum(1)).min(), abs=1e-5)


def test_closed_medium_has_no_bubble_point_and_bad_images_exit_2(tmp_path):
    solid = np.zeros((6, 8, 8), bool)
    solid[3] = True  # a solid sheet
    _, r, _ = local_thickness(~solid)
    assert bubble_point_radius(r) == 0.0
    with pytest.raises(BadInputError, match="no solid"):
        wf.analyze(VoxelImage(np.zeros((4, 8, 8), bool), 1e-6))
    with pytest.raises(BadInputError, match="no void"):
        wf.analyze(VoxelImage(np.ones((4, 8, 8), bool), 1e-6))
    raw = tmp_path / "img.raw"
    raw.write_bytes(bytes(10))
    assert main(["analyze", str(raw)]) == 2  # no sidecar
    (tmp_path / "img.raw.json").write_text(json.dumps({"shape_zyx": [2, 2, 2], "dtype": "uint8"}))
    assert main(["analyze", str(raw)]) == 2  # 10 bytes, not 8
    assert main(["analyze", str(tmp_path / "missing.tif")]) == 2
    (tmp_path / "x.png").write_bytes(b"x")
    assert main(["analyze", str(tmp_path / "x.png")]) == 2


@pytest.fixture(scope="module")
def mat(tmp_path_factory):
    d = tmp_path_factory.mktemp("an")
    res = wf.run(wf.Scene.from_toml(TINY_MAT).with_overrides({"domain.size_um": [40.0, 40.0]}), device="cpu")
    res.save(d / "mat.h5")
    return d, wf.load_result(d / "mat.h5")


def test_every_export_format_reads_back_the_same_voxels(mat, tmp_path):
    d, res = mat
    imgs = {}
    for fmt in ("vti", "raw", "xdmf", "tiff"):
        if fmt == "tiff":
            pytest.importorskip("tifffile")
        wf.export(res, tmp_path / f"m.{fmt}", voxel_um=1.0)
        imgs[fmt] = read_image(tmp_path / f"m.{fmt}")
    ref = imgs["vti"]
    assert ref.voxel_m == pytest.approx(res["domain/size_m"][0] / ref.shape[2], rel=1e-9)
    for fmt, img in imgs.items():
        assert np.array_equal(img.solid, ref.solid), fmt
        assert img.voxel_m == pytest.approx(ref.voxel_m, rel=1e-9), fmt
    # the analysis voxelizes the result with the same field: the same solid voxels, layer by layer
    own = from_result(res, voxel_um=1.0, z_top_m=ref.thickness_m)
    n = min(own.shape[0], ref.shape[0])
    assert np.array_equal(own.solid[:n], ref.solid[:n])
    # ParaView writes VTI zlib-compressed (appended raw) or base64 inline: the same image from both
    vals = ref.solid.astype(np.uint8).tobytes()
    nz, ny, nx = ref.shape
    block = zlib.compress(vals)
    head = np.array([1, len(vals), len(vals), len(block)], dtype="<u8").tobytes()
    for mode in ("appended", "binary"):
        if mode == "appended":
            arr = '<DataArray type="UInt8" Name="s" format="appended" offset="0"/>'
            tail = b'<AppendedData encoding="raw">_' + head + block + b"</AppendedData></VTKFile>"
        else:
            arr = (f'<DataArray type="UInt8" Name="s" format="binary">{base64.b64encode(head).decode()}'
                   f'{base64.b64encode(block).decode()}</DataArray>')
            tail = b"</VTKFile>"
        xml = (f'<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" header_type="UInt64" '
               f'compressor="vtkZLibDataCompressor"><ImageData WholeExtent="0 {nx} 0 {ny} 0 {nz}" Origin="0 0 0" '
               f'Spacing="1 1 1"><Piece Extent="0 {nx} 0 {ny} 0 {nz}"><CellData>{arr}</CellData></Piece>'
               '</ImageData>')
        if mode == "binary":
            xml += "</VTKFile>"
            tail = b""
        p = tmp_path / f"pv_{mode}.vti"
        p.write_bytes(xml.encode() + tail)
        img = read_image(p, voxel_um=1.0)
        assert np.array_equal(img.solid, ref.solid), mode


def test_analyze_a_mat(mat, tmp_path, capsys):
    d, res = mat
    rep = wf.analyze(res)
    # the voxel porosity of the caliper slab is the summary's porosity (exact volumes) to the voxels' error
    assert rep["porosity"] == pytest.approx(res.summary["porosity"], abs=0.01)
    assert rep["sample_thickness_um"] == pytest.approx(res.summary["thickness_um"], abs=rep["voxel_um"])
    lo = rep["voxel_um"]
    assert lo <= rep["bubble_point_diameter_um"] <= rep["pore_diameter_max_um"] + 1e-9
    assert rep["pore_diameter_median_um"] <= rep["pore_diameter_d90_um"] <= rep["pore_diameter_max_um"] + 1e-9
    assert sum(rep["pore_size_distribution"]["volume_fraction"]) == pytest.approx(1.0)
    a = np.array(rep["orientation_tensor"])
    assert np.trace(a) == pytest.approx(1.0) and a[2, 2] < 0.1  # a mat lies flat
    pytest.importorskip("matplotlib")
    png = tmp_path / "a.png"
    assert main(["analyze", str(d / "mat.h5"), "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for k in ("pore_diameter_mean_um", "pore_diameter_median_um", "pore_diameter_d90_um",
              "bubble_point_diameter_um", "orientation_tensor", "porosity"):
        assert k in out
    assert out["porosity"] == pytest.approx(rep["porosity"], rel=1e-12)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["analyze", str(d / "mat.h5"), "--sample", "middle"]) == 2


def test_sweep_filter_and_analysis_columns(tmp_path):
    pytest.importorskip("distributed")
    base = wf.Scene.from_toml(TINY_MAT).with_overrides({"domain.size_um": [30.0, 30.0]})
    res = wf.sweep(base, {"fibers.diameter_um": [2.5, 3.0]}, tmp_path / "sw", n_workers=1, device="cpu",
                   filter={"particle_nm": "300"}, analyze={}, flow={"voxel_um": 1.0})
    assert res.n_failed == 0
    import pandas as pd

    table = pd.read_csv(tmp_path / "sw" / "sweep.csv")
    for row in table.to_dict("records"):
        r = wf.load_result(tmp_path / "sw" / "runs" / f"{row['run']}.h5")
        rep = wf.filtration(r, 10.0, "300")
        assert row["pressure_drop_Pa"] == pytest.approx(rep.pressure_drop, rel=1e-9)
        assert row["efficiency_300nm"] == pytest.approx(rep.efficiency[0], rel=1e-9)
        assert row["a_xx"] + row["a_yy"] + row["a_zz"] == pytest.approx(1.0, abs=1e-6)
        assert row["efficiency_mpps"] <= row["efficiency_300nm"] + 1e-12  # the MPPS penetrates most
        assert row["pore_diameter_mean_um"] > 0
        assert row["flow_pressure_drop_Pa"] == pytest.approx(wf.flow(r, voxel_um=1.0, device="cpu")["pressure_drop_Pa"],
                                                             rel=1e-9)
    with pytest.raises(BadInputError, match="pressure-drop"):
        wf.sweep(base, {"fibers.diameter_um": [2.5]}, tmp_path / "sw2", filter={"pressure_drop": "darcy"})
    assert not (tmp_path / "sw2").exists()


def test_a_sample_that_would_not_fit_is_refused(monkeypatch):
    import warpfiber.analysis.pores as pores

    monkeypatch.setattr(pores, "BYTES_PER_VOXEL", 10**15)
    solid = np.zeros((4, 8, 8), bool)
    solid[:, 0] = True
    with pytest.raises(BadInputError, match="GiB of memory"):
        wf.analyze(VoxelImage(solid, 1e-6))
