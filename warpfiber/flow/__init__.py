"""Structure-resolved flow: permeability and pressure drop solved on the medium's own geometry
(issue 25; ``warpfiber flow``, ``wf.flow``; docs/flow.md).

The sample (a result voxelized with the export's distance field, or a voxel image a user brings) is
periodic in x and y; flow is along z. Without ``periodic_z`` fluid buffer layers are added before and
after it and the whole box is driven by a uniform body force g along z, periodic in z: in the buffers
(pure fluid, no walls) the pressure stays flat, so the sample carries the whole drop ΔP = g L_box
(lattice units) and k = ν U L_sample / (g L_box), U the superficial velocity (mean u_z over every node).
With ``periodic_z`` the sample is a unit cell: k = ν U / g. The solver is lattice Boltzmann D3Q19 TRT
with Λ = 3/16 (:mod:`warpfiber.flow.lbm`); Stokes flow is linear, so the pressure drop at any face
velocity follows from k by Darcy's law, ΔP = μ U L / k.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..errors import BadInputError

#: node updates per second assumed for the up-front time estimate (measured: docs/flow.md)
CPU_MLUPS, GPU_MLUPS = 9.0, 2000.0
#: default voxel: the thinnest solid's diameter / this (docs/flow.md: the convergence study)
DEFAULT_PER_DIAMETER = 6.0
AIR = {"viscosity_Pa_s": 1.81e-5, "density_kg_m3": 1.204, "mean_free_path_nm": 66.5}
RANGES = {"velocity_cm_s": (1e-6, 1e4), "viscosity_Pa_s": (1e-7, 1e3), "tol": (1e-6, 1e-1),
          "buffer_voxels": (0, 10_000), "max_steps": (1, 10**9), "tau_plus": (0.51, 5.0)}


def _check(name, v, integer=False):
    lo, hi = RANGES[name]
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
    if ok and integer:
        ok = float(v).is_integer()
    if not ok:
        raise BadInputError(f"{name} must be {'an integer' if integer else 'a number'} from {lo:g} to {hi:g} "
                            f"(got {v!r})", key=f"--{name.replace('_', '-')}")
    return int(v) if integer else float(v)


MAX_NODES = 2**31 // 4 - 1  # one direction's float32 row of the (19, nodes) populations within a 32-bit byte stride


def memory_bytes(shape) -> int:
    """Device bytes of a solve on a box of ``shape`` nodes (populations, mask, the field read-back)."""
    from .lbm import BYTES_PER_NODE

    return int(np.prod(shape)) * (BYTES_PER_NODE + 16)


def _check_fits(shape, device: str, h: float):
    from ..device import init_warp

    wp = init_warp()
    nodes = int(np.prod(shape))
    if nodes > MAX_NODES:
        raise BadInputError(f"the flow solve on {shape[2]}×{shape[1]}×{shape[0]} nodes of {h * 1e6:.4g} µm has "
                            f"{nodes:,} nodes, more than the {MAX_NODES:,} one population row may hold (Warp's "
                            "32-bit byte strides); use a larger --voxel-um or a smaller sample", key="--voxel-um")
    need = memory_bytes(shape)
    free = wp.get_device(device).free_memory
    if free and need > 0.9 * free:
        raise BadInputError(f"the flow solve on {shape[2]}×{shape[1]}×{shape[0]} nodes of {h * 1e6:.4g} µm needs "
                            f"about {need / 2**30:.3g} GiB on {device} but {free / 2**30:.3g} GiB are free (about "
                            f"{memory_bytes((1, 1, 1))} B per node); use a larger --voxel-um or a smaller sample",
                            key="--voxel-um")


def flow(obj, voxel_um: float | None = None, velocity_cm_s: float = 10.0, viscosity_Pa_s: float = AIR["viscosity_Pa_s"],
         device: str = "auto", periodic_z: bool = False, buffer_voxels: int | None = None, tol: float = 1e-5,
         max_steps: int = 2_000_000, tau_plus: float = 2.5, fields: str | Path | None = None,
         progress: bool = False, mean_free_path_nm: float = AIR["mean_free_path_nm"],
         density_kg_m3: float = AIR["density_kg_m3"], warm_start: bool = True) -> dict:
    """Steady Stokes flow along z through ``obj`` (a Result, a result file, a voxel image file or a
    :class:`~warpfiber.voxels.VoxelImage`; nonzero = solid).

    Args:
        voxel_um: voxel size (µm); default the thinnest solid's diameter / 6 for a result, the image's
            own size for an image.
        velocity_cm_s: face velocity for ``pressure_drop_Pa`` (default 10 cm/s).
        viscosity_Pa_s: fluid viscosity (default air at 20 °C).
        periodic_z: the sample tiles along z (a unit cell): no buffers, periodic in z.
        buffer_voxels: fluid layers before and after the sample (default max(4, nz / 10)).
        tol: convergence: the estimated relative distance of the flow rate from its steady value.
        tau_plus: TRT symmetric relaxation time (the permeability does not depend on it; it sets
            how fast the solve converges).
        fields: a ``.vti`` file for the velocity (m/s) and pressure (Pa) at the face velocity.
        warm_start: start from the solve on voxels twice as large (1/8 of the nodes), scaled to this
            grid (u × 4, ρ' × 2: Stokes at the same lattice force); the steady state is the same (the
            scheme is linear, its steady state unique), reached in fewer steps.

    Returns ``permeability_m2``, ``pressure_drop_Pa``, ``svf``, ``sample_thickness_um``, ``voxel_um``,
    ``voxels`` (nx, ny, nz of the sample), ``buffer_voxels``, ``reynolds_number``, ``knudsen_number``
    (2λ/d_f, None for an image), ``slip_note``, ``residual``, ``steps``, ``converged``, ``wall_s``,
    ``mlups``, ``device``, ``bytes_per_node``, and the inputs."""
    from ..device import resolve_device
    from ..progress import Progress
    from ..results import Result
    from ..safety import check_outputs, hold_outputs
    from ..voxels import VoxelImage, from_result, read_image, result_of
    from .lbm import BYTES_PER_NODE, LBM, Relaxation, solve

    t0 = time.perf_counter()
    velocity_cm_s = _check("velocity_cm_s", velocity_cm_s)
    viscosity_Pa_s = _check("viscosity_Pa_s", viscosity_Pa_s)
    tol = _check("tol", tol)
    max_steps = _check("max_steps", max_steps, integer=True)
    tau_plus = _check("tau_plus", tau_plus)
    if buffer_voxels is not None:
        buffer_voxels = _check("buffer_voxels", buffer_voxels, integer=True)
    if fields is not None:
        fields = Path(fields)
        if fields.suffix.lower() != ".vti":
            raise BadInputError("the flow fields are written as VTI: give a .vti file", key="-o", file=str(fields))
    dev = resolve_device(device)
    if fields is not None:  # before any work: never over the input, never a folder or a device
        check_outputs([(fields, "-o")], [getattr(obj, "path", None) if isinstance(obj, (Result, VoxelImage)) else obj])
    result, d_f, t_sample = result_of(obj, "flow through"), None, None
    if result is not None:
        img = from_result(result, voxel_um, dev, default_per_diameter=DEFAULT_PER_DIAMETER)
        d_f = img.meta.get("fiber_diameter_m")
        t = result.summary.get("thickness_um")  # the headline: a mat's caliper thickness, a cake's mean surface
        t_sample = float(t) * 1e-6 if t else None
    else:
        img = obj if isinstance(obj, VoxelImage) else read_image(obj, voxel_um)
    solid = img.solid
    h = img.voxel_m
    nz, ny, nx = solid.shape
    if not solid.any():
        raise BadInputError("the image holds no solid: the permeability of empty space is infinite",
                            file=img.source)
    if solid.all():
        raise BadInputError("the image holds no fluid", file=img.source)
    if not periodic_z and not _has_path(~solid):
        raise BadInputError("no fluid path joins the bottom face to the top face: the sample is closed "
                            "(zero permeability)", file=img.source)
    thin = _thinnest_solid_voxels(solid)
    warnings = []
    if thin is not None and thin < 3:
        warnings.append(f"the thinnest solid is {thin:.3g} voxels across (under 3): the solve is not resolved; "
                        "use a smaller --voxel-um")
    if t_sample is None:
        t_sample = nz * h
    buf = 0 if periodic_z else (max(4, nz // 10) if buffer_voxels is None else buffer_voxels)
    box = np.concatenate([np.zeros((buf, ny, nx), bool), solid, np.zeros((buf, ny, nx), bool)]) if buf else solid
    _check_fits(box.shape, dev, h)
    lbm = LBM(box, dev, Relaxation(tau_plus))
    # steps to converge grow as the sample's height squared over ν (0.11 nz²/ν on this project's mats)
    est = 0.11 * nz * nz / lbm.relax.nu * lbm.n / (CPU_MLUPS if dev == "cpu" else GPU_MLUPS) / 1e6
    if est > 300:
        msg = (f"about {lbm.n / 1e6:.3g} M nodes and {0.11 * nz * nz / lbm.relax.nu:.3g} steps: expect roughly "
               f"{est / 60:.3g} min on {dev}; a larger --voxel-um (cost ∝ voxel⁻⁵) or a GPU is faster")
        warnings.append(msg)
        if progress:
            import sys

            print(f"warpfiber flow: {msg}", file=sys.stderr, flush=True)
    g = 1e-6  # any: the scheme is linear in g
    bar = Progress(None, "step", enabled=progress, desc="flow")
    coarse_steps = 0
    try:
        if warm_start:
            coarse_steps = _warm_start(lbm, box, g, dev, tau_plus, max_steps)
        run = solve(lbm, g, tol=tol, max_steps=max_steps, progress=bar)
    finally:
        bar.close()
    U = run["U"]
    n_box = box.shape[0]
    L_lu = t_sample / h  # the sample thickness in lattice units (a result's thickness_um)
    k_lu = lbm.relax.nu * U * (1.0 if periodic_z else L_lu / n_box) / g
    if not (k_lu > 0 and math.isfinite(k_lu)):
        raise BadInputError("no flow passes the sample (zero permeability): its pores do not connect",
                            file=img.source)
    k = k_lu * h * h
    u_face = velocity_cm_s * 1e-2
    dp = viscosity_Pa_s * u_face * t_sample / k
    L_ref = d_f if d_f else math.sqrt(k)
    out = {
        "permeability_m2": k,
        "pressure_drop_Pa": dp,
        "velocity_cm_s": velocity_cm_s,
        "viscosity_Pa_s": viscosity_Pa_s,
        "svf": float(np.count_nonzero(solid)) * h**3 / (nx * ny * h * h * t_sample),
        "sample_thickness_um": t_sample * 1e6,
        "voxel_um": h * 1e6,
        "voxels": [nx, ny, nz],
        "buffer_voxels": buf,
        "periodic_z": periodic_z,
        "reynolds_number": density_kg_m3 * u_face * L_ref / viscosity_Pa_s,
        "reynolds_length": "fiber diameter" if d_f else "sqrt(permeability)",
        "knudsen_number": 2 * mean_free_path_nm * 1e-9 / d_f if d_f else None,
        "residual": run["residual"],
        "converged": run["converged"],
        "steps": run["steps"],
        "coarse_steps": coarse_steps,
        "tau_plus": tau_plus,
        "solve_s": run["wall_s"],
        "mlups": lbm.n * run["steps"] / max(run["wall_s"], 1e-9) / 1e6,
        "bytes_per_node": BYTES_PER_NODE,
        "device": dev,
        "source": img.source,
        "warnings": warnings,
    }
    kn = out["knudsen_number"]
    out["slip_note"] = (f"Kn = {kn:.3g}: slip at the fibre surface lowers the real pressure drop (no-slip here; "
                        "compare filter --pressure-drop pich or ksf)") if kn is not None and kn >= 0.1 else None
    if not run["converged"]:
        warnings.append(f"not converged in {run['steps']} steps (residual {run['residual']:.2e} > tol {tol:g})")
    if fields is not None:
        with hold_outputs([fields]):
            _write_fields(fields, lbm, g, buf, h, u_face / U if U else 0.0, viscosity_Pa_s, img.origin_m)
        out["fields"] = str(fields)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _warm_start(lbm, box: np.ndarray, g: float, dev: str, tau_plus: float, max_steps: int) -> int:
    """Solve on 2×2×2 blocks (solid where at least half the block is) to 1e-3, and start ``lbm`` from its
    flow scaled to the fine grid; the coarse solve's steps, or 0 where the box does not halve (odd x or
    y, under 16 nodes a side) or the coarse image closes."""
    from .lbm import LBM, Relaxation, solve

    nz, ny, nx = box.shape
    if nx % 2 or ny % 2 or min(nx, ny, nz) < 16:
        return 0
    b = box if nz % 2 == 0 else np.concatenate([box, np.zeros((1, ny, nx), bool)])
    c = b.reshape(b.shape[0] // 2, 2, ny // 2, 2, nx // 2, 2).sum(axis=(1, 3, 5)) >= 4
    if c.all() or not _has_path(~c):
        return 0
    coarse = LBM(c, dev, Relaxation(tau_plus))
    solve(coarse, g, tol=1e-3, max_steps=max_steps)
    rho, u = coarse.fields(g)
    up = lambda a: a.repeat(2, 0).repeat(2, 1).repeat(2, 2)[:nz]  # noqa: E731
    lbm.set_equilibrium(2.0 * up(rho), 4.0 * up(u))
    return coarse.steps


def _has_path(void: np.ndarray) -> bool:
    from ..analysis.pores import percolates

    try:
        return percolates(void)
    except BadInputError:  # no scipy: the solve itself finds a closed sample (zero flow)
        return True


def _thinnest_solid_voxels(solid: np.ndarray) -> float | None:
    """The typical thickness (voxels) of the solids: the median over the solid's medial voxels (local
    maxima of the distance to the void d) of 2 d − 1; None without scipy."""
    try:
        from scipy import ndimage
    except ImportError:
        return None
    d = ndimage.distance_transform_edt(solid)
    if not d.any():
        return None
    ridge = (d >= ndimage.maximum_filter(d, size=3)) & solid
    vals = d[ridge]
    return float(2 * np.median(vals) - 1) if len(vals) else None


def _write_fields(path: Path, lbm, g: float, buf: int, h: float, u_scale: float, mu: float, origin):
    """VTI with CellData ``solid`` (UInt8), ``velocity`` (m/s, 3 × Float32) and ``pressure`` (Pa, the
    full pressure, dropping through the sample), of the sample (buffers cut)."""
    from ..results import atomic_write_via

    rho, u = lbm.fields(g)
    nzb = lbm.shape[0]
    z = np.arange(nzb, dtype=np.float64)[:, None, None]
    p_lu = rho / 3.0 - g * z  # ρ'/3 plus the body force's equivalent gradient
    # Stokes: u_phys = u_lu × (U_face / U_lu); p_phys = p_lu × μ u_scale / (ν h)
    p = (p_lu * mu * u_scale / (lbm.relax.nu * h)).astype(np.float32)
    v = (u * u_scale).astype(np.float32)
    sl = slice(buf, nzb - buf) if buf else slice(None)
    solid = lbm.solid.numpy().reshape(lbm.shape)[sl]
    p, v = p[sl], v[sl]
    p[solid != 0] = np.nan
    p -= np.nanmax(p)
    nz, ny, nx = solid.shape
    arrays = [("solid", "UInt8", 1, solid.astype(np.uint8)), ("velocity", "Float32", 3, v),
              ("pressure", "Float32", 1, np.nan_to_num(p, nan=0.0))]
    ext = f"0 {nx} 0 {ny} 0 {nz}"
    s = 1e6  # µm, as export writes
    head, blobs, off = [], [], 0
    for name, typ, ncomp, a in arrays:
        b = np.ascontiguousarray(a).tobytes()
        head.append(f'        <DataArray type="{typ}" Name="{name}" NumberOfComponents="{ncomp}" format="appended" '
                    f'offset="{off}"/>\n')
        blobs.append(np.uint64(len(b)).tobytes() + b)
        off += 8 + len(b)
    xml = ('<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" '
           'header_type="UInt64">\n  <!-- warpfiber units="um" (Origin and Spacing); velocity m/s, pressure Pa -->\n'
           f'  <ImageData WholeExtent="{ext}" Origin="{origin[0] * s:.12g} {origin[1] * s:.12g} {origin[2] * s:.12g}" '
           f'Spacing="{h * s:.12g} {h * s:.12g} {h * s:.12g}">\n    <Piece Extent="{ext}">\n'
           '      <CellData Scalars="pressure" Vectors="velocity">\n' + "".join(head) +
           '      </CellData>\n    </Piece>\n  </ImageData>\n  <AppendedData encoding="raw">\n   _')

    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(xml.encode())
            for b in blobs:
                f.write(b)
            f.write(b"\n  </AppendedData>\n</VTKFile>\n")

    atomic_write_via(path, write)
