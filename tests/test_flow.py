"""The structure-resolved flow solve (issue 25): lattice Boltzmann D3Q19 TRT against closed forms and
published tables, its invariances, and the command on a mat."""

import json
import math

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.cli import main
from warpfiber.errors import BadInputError
from warpfiber.flow.lbm import LBM, Relaxation, solve
from warpfiber.voxels import VoxelImage, read_image

from conftest import TINY_MAT, needs_cuda


def k_of(solid, **kw):
    return wf.flow(VoxelImage(solid, 1.0), periodic_z=True, device="cpu", tol=1e-6, **kw)["permeability_m2"]


def test_plane_poiseuille_is_exact_at_the_nodes():
    # walls normal to x (one solid layer, periodic), flow along z: u(s) = g s (H − s) / (2ν) at the nodes
    H, g = 7, 1e-6
    solid = np.zeros((2, 1, H + 1), bool)
    solid[:, :, 0] = True
    for tau in (0.8, 2.5):
        m = LBM(solid, "cpu", Relaxation(tau))
        assert solve(m, g, tol=1e-6)["converged"]
        _, u = m.fields(g)
        s = np.arange(1, H + 1) - 0.5
        exact = g * s * (H - s) / (2 * m.relax.nu)
        assert np.max(np.abs(u[0, 0, 1:, 2] / exact - 1)) < 2e-5  # float32 populations
        assert np.abs(u[..., :2]).max() < 1e-6 * exact.max()


def cylinder(s, R, c=(0.0, 0.0), axis="x"):
    """A periodic square cell s × s with one cylinder of radius R at its centre (+ offset c), as a
    (z, y, x) image one voxel deep along the cylinder axis."""
    i = np.arange(s) + 0.5
    A, B = np.meshgrid(i, i, indexing="xy")
    d = np.hypot(A - s / 2 - c[0], B - s / 2 - c[1]) <= R
    return d[:, :, None] if axis == "x" else d[None]


def sangani_acrivos_square(phi):
    """Flow across a square array: F/(μU) per unit length (Sangani & Acrivos 1982, Eq. 4.6)."""
    return 4 * math.pi / (-0.5 * math.log(phi) - 0.738 + phi - 0.887 * phi**2 + 2.038 * phi**3)


def drummond_tahir_along_square(phi):
    """Flow along a square array: k / a² (Drummond & Tahir 1984)."""
    return (-math.log(phi) - 1.476 + 2 * phi - 0.5 * phi**2) / (4 * phi)


def drummond_tahir_across_hex(phi):
    """Flow across a hexagonal array: F/(μU) per unit length (Drummond & Tahir 1984)."""
    return 4 * math.pi / (-0.5 * math.log(phi) - 0.745 + phi - 0.25 * phi**2)


OFFSETS = [(0.0, 0.0), (0.25, 0.1), (0.4, 0.35), (0.15, 0.45)]  # sub-voxel placements, averaged


@pytest.mark.parametrize("R,tol", [(4.0, 0.04), (8.0, 0.02)])
def test_square_cylinder_arrays_against_the_tables(R, tol):
    s = int(round(R * math.sqrt(math.pi / 0.1)))
    phi = math.pi * R * R / s**2
    across = np.mean([k_of(cylinder(s, R, c)) for c in OFFSETS])
    assert across == pytest.approx(s * s / sangani_acrivos_square(phi), rel=tol)
    along = np.mean([k_of(cylinder(s, R, c, axis="z")) for c in OFFSETS])
    assert along == pytest.approx(drummond_tahir_along_square(phi) * R * R, rel=tol)


def test_hexagonal_cylinder_array_across():
    R, a = 5.0, 30
    b = int(round(a * math.sqrt(3)))  # 52: the rectangular cell of a hexagonal array, 0.07 % off regular
    j, k = np.arange(a) + 0.5, np.arange(b) + 0.5
    Y, Z = np.meshgrid(j, k, indexing="xy")
    solid = np.zeros((b, a), bool)
    for cy, cz in ((0, 0), (a, 0), (0, b), (a, b), (a / 2, b / 2)):
        solid |= np.hypot(Y - cy, Z - cz) <= R
    phi = 2 * math.pi * R * R / (a * b)
    k = k_of(solid[:, :, None])
    assert k == pytest.approx((a * b / 2) / drummond_tahir_across_hex(phi), rel=0.04)


def test_simple_cubic_spheres_against_hasimoto():
    def K(phi):  # Sangani & Acrivos 1982 (Hasimoto's series continued): F = 6πμaU K
        c = phi ** (1 / 3)
        return 1 / (1 - 1.7601 * c + c**3 - 1.5593 * c**6 + 3.9799 * c**8 - 3.0734 * c**10)
    for R, s, tol in ((4.0, 16, 0.05), (6.0, 24, 0.03)):
        g = np.arange(s) + 0.5
        Z, Y, X = np.meshgrid(g, g, g, indexing="ij")
        solid = np.sqrt((X - s / 2) ** 2 + (Y - s / 2) ** 2 + (Z - s / 2) ** 2) <= R
        phi = 4 / 3 * math.pi * R**3 / s**3
        assert k_of(solid) == pytest.approx(s**3 / (6 * math.pi * R * K(phi)), rel=tol)


def test_permeability_does_not_depend_on_the_viscosity():
    solid = cylinder(33, 6.0, (0.2, 0.1))
    ks = [k_of(solid, tau_plus=t) for t in (0.8, 1.5, 3.0)]
    assert max(ks) / min(ks) - 1 < 2e-4  # Λ = 3/16: the relaxation time only sets the convergence speed


def test_buffers_carry_no_pressure_drop():
    # a stack of cylinder rows across the flow, solved as a unit cell and as a sample between buffers
    cell = cylinder(25, 4.0)
    sample = np.concatenate([cell] * 4)
    periodic = wf.flow(VoxelImage(sample, 1e-6), periodic_z=True, device="cpu", tol=1e-6)
    buffered = wf.flow(VoxelImage(sample, 1e-6), device="cpu", tol=1e-6, buffer_voxels=12)
    assert buffered["buffer_voxels"] == 12
    # entrance and exit effects of four rows are small; the buffers themselves add nothing
    assert buffered["permeability_m2"] == pytest.approx(periodic["permeability_m2"], rel=0.03)
    # ΔP = μ U L / k
    assert periodic["pressure_drop_Pa"] == pytest.approx(1.81e-5 * 0.1 * sample.shape[0] * 1e-6
                                                          / periodic["permeability_m2"], rel=1e-9)


def test_bad_images_exit_2(tmp_path):
    sheet = np.zeros((8, 6, 6), bool)
    sheet[4] = True
    with pytest.raises(BadInputError, match="no fluid path"):
        wf.flow(VoxelImage(sheet, 1e-6), device="cpu")
    with pytest.raises(BadInputError, match="no solid"):
        wf.flow(VoxelImage(np.zeros((4, 6, 6), bool), 1e-6), device="cpu")
    with pytest.raises(BadInputError, match="velocity"):
        wf.flow(VoxelImage(cylinder(11, 2.0), 1e-6), velocity_cm_s=float("nan"), device="cpu")
    raw = tmp_path / "s.raw"
    sheet.astype(np.uint8).tofile(raw)
    (tmp_path / "s.raw.json").write_text(json.dumps({"shape_zyx": [8, 6, 6], "dtype": "uint8", "voxel_size": 1,
                                                     "units": "um"}))
    assert main(["flow", str(raw), "--quiet"]) == 2
    assert main(["flow", str(raw), "--velocity-cm-s", "inf"]) == 2
    assert main(["flow", str(raw), "-o", str(tmp_path / "f.png")]) == 2
    assert not (tmp_path / "f.png").exists()


def test_flow_through_a_mat(tmp_path, capsys, monkeypatch):
    res = wf.run(wf.Scene.from_toml(TINY_MAT).with_overrides({"domain.size_um": [30.0, 30.0]}), device="cpu")
    res.save(tmp_path / "m.h5")
    vti = tmp_path / "f.vti"
    assert main(["flow", str(tmp_path / "m.h5"), "--voxel-um", "0.6", "--json", "-o", str(vti)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for k in ("permeability_m2", "pressure_drop_Pa", "svf", "sample_thickness_um", "voxel_um", "reynolds_number",
              "knudsen_number", "residual", "steps", "wall_s", "mlups"):
        assert k in out
    assert out["converged"] and out["residual"] < 1e-5
    assert out["sample_thickness_um"] == pytest.approx(res.summary["thickness_um"])
    # the voxel SVF over the headline thickness is the summary's, to the voxels' error
    assert out["svf"] == pytest.approx(res.summary["svf"], rel=0.15)
    # the warm start (a coarse solve scaled up) reaches the same steady state in fewer steps
    assert out["coarse_steps"] > 0
    cold = wf.flow(res, voxel_um=0.6, device="cpu", warm_start=False)
    assert cold["coarse_steps"] == 0 and cold["steps"] > out["steps"]
    assert cold["pressure_drop_Pa"] == pytest.approx(out["pressure_drop_Pa"], rel=1e-4)
    # Stokes: the pressure drop is linear in the face velocity
    twice = wf.flow(res, voxel_um=0.6, velocity_cm_s=20.0, device="cpu")
    assert twice["pressure_drop_Pa"] == pytest.approx(2 * out["pressure_drop_Pa"], rel=1e-9)
    assert out["knudsen_number"] == pytest.approx(2 * 66.5e-9 / (res.summary["fiber_diameter_um"] * 1e-6))
    # the fields: the same solid voxels as the analysis sees, the pressure falling along the flow
    img = read_image(vti)
    assert img.shape[::-1] == tuple(out["voxels"])
    import re
    text = vti.read_bytes()
    assert b'Name="velocity"' in text and b'Name="pressure"' in text
    assert re.search(rb'units="um"', text)
    # filter --pressure-drop flow uses the solve (at the flow's default voxel, coarsened here for time)
    import sys

    from warpfiber.filtration import FiltrationModel

    monkeypatch.setattr(sys.modules["warpfiber.flow"], "DEFAULT_PER_DIAMETER", 3.0)  # wf.flow is the function
    rep = wf.filtration(wf.load_result(tmp_path / "m.h5"), 10.0, "300", model=FiltrationModel("flow"))
    assert rep.pressure_drop == pytest.approx(wf.flow(res, device="cpu")["pressure_drop_Pa"], rel=1e-6)
    assert main(["filter", "--fiber-diameter-um", "3", "--svf", "0.1", "--thickness-um", "50",
                 "--pressure-drop", "flow"]) == 2


@needs_cuda
def test_cpu_and_gpu_agree():
    solid = cylinder(33, 6.0, (0.2, 0.1))
    k_cpu = wf.flow(VoxelImage(solid, 1.0), periodic_z=True, device="cpu", tol=1e-6)
    k_gpu = wf.flow(VoxelImage(solid, 1.0), periodic_z=True, device="cuda:0", tol=1e-6)
    # the same arithmetic per node; only the flux sum's atomics (the residual) differ in order
    assert k_gpu["permeability_m2"] == pytest.approx(k_cpu["permeability_m2"], rel=1e-5)


def test_a_box_past_one_population_row_is_refused_up_front(monkeypatch):
    """The populations are (19, nodes) float32 arrays; Warp's byte strides are 32-bit, so one row holds at
    most 2³¹/4 nodes (537 M: past an 80 GB card's memory anyway). A flat array of 19 × nodes failed inside
    Warp at 113 M nodes (a 1 mm² × 100 µm mat at 0.75 µm, measured on an H100); a box past the row limit
    is refused with the node count before anything is allocated (the limit lowered here to test it)."""
    import sys

    flow_mod = sys.modules["warpfiber.flow"]  # (the package's name is also its function's)
    img = VoxelImage(np.repeat(cylinder(16, 4.0), 4, axis=2), 1.0)
    monkeypatch.setattr(flow_mod, "MAX_NODES", 16 * 16 * 4 - 1)
    with pytest.raises(BadInputError, match="1,024 nodes"):
        wf.flow(img, periodic_z=True)
    monkeypatch.setattr(flow_mod, "MAX_NODES", 16 * 16 * 4)
    assert wf.flow(img, periodic_z=True, tol=1e-4)["permeability_m2"] > 0
