"""Geometry export for CFD meshing and voxel solvers: ``wf.export`` and ``warpfiber export``.

One pipeline for every format: the solids of a result (fibre capsule chains, spacer and dust
spheres) -> their signed-distance field on a node grid, built slab by slab on the Warp device
(``kernels/export.py``) -> either marching cubes (scikit-image) per slab, streamed to the surface
file, or the inside test per voxel, streamed to the volume file. The union of all solids is one
field, so the surface is ONE closed, manifold, non-self-intersecting mesh with the unions resolved;
the export box closes it with flat caps. Memory is one slab (``slab_mb``) whatever the export size.

Formats (from the suffix or ``format``): surfaces ``stl`` (binary; ``ascii=True`` for ASCII with
named solids), ``obj``, ``ply``; volumes ``vti`` (VTK ImageData), ``raw`` (+ ``.raw.json``
sidecar), ``xdmf`` (+ ``.h5``; ParaView), ``tiff`` (tifffile, optional). Why marching cubes from
scikit-image: on one CPU core it meshed a 128³ sphere field 9× faster than Warp's
``IsoSurfaceMarchingCubes`` (0.075 s vs 0.67 s, measured here) and yields watertight, consistently
oriented meshes; the field itself is the expensive part and runs on the Warp device.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np

from ..errors import BadInputError
from .field import Grid, SDFField, make_grid, slabs, voxel_layers
from .solids import LABELS, Solids, from_result

MESH_FORMATS = ("stl", "obj", "ply")
VOXEL_FORMATS = ("vti", "raw", "xdmf", "tiff")
FORMATS = MESH_FORMATS + VOXEL_FORMATS
_SUFFIX = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".vti": "vti", ".raw": "raw", ".xdmf": "xdmf",
           ".xmf": "xdmf", ".tif": "tiff", ".tiff": "tiff"}
UNITS = {"um": 1e6, "m": 1.0}

__all__ = ["export", "FORMATS", "Grid", "Solids", "from_result", "make_grid", "marching_cubes"]


def _format(path: Path, fmt: str | None, key: str | None = None) -> str:
    if fmt:
        f = fmt.lower().lstrip(".")
        f = {"tif": "tiff", "xmf": "xdmf"}.get(f, f)
        if f not in FORMATS:
            raise BadInputError(f'unknown export format "{fmt}"; allowed: {", ".join(FORMATS)}', key="--format")
        return f
    f = _SUFFIX.get(path.suffix.lower())
    if f is None:
        raise BadInputError(f'cannot tell the format from the suffix "{path.suffix}"; use one of '
                            f'{", ".join(sorted(_SUFFIX))} or give --format ({", ".join(FORMATS)})', file=str(path), key=key)
    return f


def check_target(path, key: str = "output.mesh") -> str:
    """The export format of ``path`` (from its suffix); BadInputError if unknown or its folder is
    missing. ``warpfiber run`` calls it before the run when the scene asks for ``output.mesh``."""
    from ..safety import check_output_path

    return _format(check_output_path(path, key), None, key)


def planned_files(path, format: str | None = None, split: bool = False, ascii: bool = False,
                  key: str | None = None) -> list[Path]:
    """Every file an export to ``path`` may write (sidecars and the per-solid files of ``split``
    included), so that all can be checked against the inputs before anything is written."""
    path = Path(path)
    fmt = _format(path, format, key)
    if fmt in MESH_FORMATS:
        if split and not (fmt == "stl" and ascii):
            return [path.with_name(f"{path.stem}_{name}{path.suffix}") for name in LABELS.values()]
        return [path]
    from .writers import raw_sidecar, xdmf_sidecar

    return {"raw": [path, raw_sidecar(path)], "xdmf": [path, xdmf_sidecar(path)]}.get(fmt, [path])


#: bounds of the numbers an export takes (µm, MB); checked by the API and the CLI alike
VOXEL_UM_RANGE = (1e-3, 1e4)
BOX_UM_LIMIT = 1e6
SLAB_MB_RANGE = (0.01, 1e6)
SUBSTRATE_UM_MAX = 1e5
#: most voxels (nodes) of one export grid: beyond, the int32 indices of the field kernels overflow
MAX_GRID_NODES_PER_AXIS = 2**31 - 1


def check_export_numbers(voxel_um=None, box_um=None, substrate_um: float = 0.0, slab_mb: float = 256.0):
    """BadInputError naming the option for a value out of its finite range (messages in µm)."""
    import math

    def finite(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    lo, hi = VOXEL_UM_RANGE
    if voxel_um is not None and not (finite(voxel_um) and lo <= voxel_um <= hi):
        hint = "; leave --voxel-um out for the default" if voxel_um == 0 else ""
        raise BadInputError(f"the voxel size must be a number between {lo:g} and {hi:g} µm (got {voxel_um:g}){hint}",
                            key="--voxel-um")
    if not (finite(substrate_um) and 0 <= substrate_um <= SUBSTRATE_UM_MAX):
        raise BadInputError(f"the substrate thickness must be a number between 0 and {SUBSTRATE_UM_MAX:g} µm "
                            f"(got {substrate_um:g})", key="--substrate-um")
    lo, hi = SLAB_MB_RANGE
    if not (finite(slab_mb) and lo <= slab_mb <= hi):
        raise BadInputError(f"the slab memory bound must be a number between {lo:g} and {hi:g} MB (got {slab_mb:g})",
                            key="--slab-mb")
    if box_um is not None:
        box_um = list(box_um)
        shown = ", ".join(f"{v:g}" if isinstance(v, (int, float)) else str(v) for v in box_um)
        if len(box_um) != 6 or not all(finite(v) for v in box_um):
            raise BadInputError(f"the box needs 6 finite numbers x0,y0,z0,x1,y1,z1 in µm (got {shown})", key="--box-um")
        if any(abs(v) > BOX_UM_LIMIT for v in box_um):
            raise BadInputError(f"the box's corners must lie within ±{BOX_UM_LIMIT:g} µm (got {shown})", key="--box-um")
        x0, y0, z0, x1, y1, z1 = box_um
        if not (x1 > x0 and y1 > y0 and z1 > z0):
            raise BadInputError(f"the box must have x1 > x0, y1 > y0, z1 > z0 (got {shown} µm)", key="--box-um")


def marching_cubes(field: np.ndarray):
    """Iso-surface 0 of a slab field (nk, nj, ni) (z, y, x order): vertices (V, 3) in grid units
    (x, y, z) and faces (F, 3), counter-clockwise seen from outside (the field is negative inside)."""
    try:
        from skimage.measure import marching_cubes as mc
    except ImportError:
        raise BadInputError("surface export needs scikit-image: pip install 'warpfiber[export]' "
                            "(voxel formats vti, raw, xdmf need nothing more)") from None
    if not (field.min() < 0.0 < field.max()):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    v, f, _, _ = mc(field, 0.0)
    # (z, y, x) -> (x, y, z) is an odd permutation of the axes: reverse the faces to keep them outward
    return v[:, ::-1].astype(np.float64), f[:, ::-1].astype(np.int64)


def export(result, path, *, format: str | None = None, voxel_um: float | None = None, units: str = "um",
           box_um=None, periodic: bool = True, substrate_um: float = 0.0, split: bool = False,
           ascii: bool = False, device: str = "cpu", slab_mb: float = 256.0, progress: bool = False) -> dict:
    """Export the solids of ``result`` (a :class:`~warpfiber.Result` or a result file) to ``path``.

    Args:
        format: one of :data:`FORMATS`; default from the suffix of ``path``.
        voxel_um: grid spacing (µm) of the volume, and of the marching-cubes grid for meshes.
            Default: the scene's ``output.voxel_um``, else the smallest solid diameter / 4 for
            volumes and / 8 for meshes (a tube then deviates from its radius by ~1 %).
        units: ``um`` (default) or ``m`` for the coordinates written.
        box_um: ``(x0, y0, z0, x1, y1, z1)`` µm, a clipped box; default the periodic tile
            [0, Lx] × [0, Ly] from the substrate's underside to one voxel above the top.
        periodic: fill the box with the periodic images of the solids (default); False writes the
            solids where the run left them, cut by the box.
        substrate_um: > 0 adds the collector as a solid slab of that thickness below z = 0.
        split: one solid per body type (fibers, spacers, particles, substrate): separate files
            ``NAME_fibers.stl`` …, or named solids in one ASCII STL; volumes get labels (1 fibres,
            2 spacers, 3 dust, 4 substrate) instead of 1 for solid.
        ascii: ASCII STL instead of binary.
        device: Warp device for the distance field.
        slab_mb: memory bound of one slab of the field (MB).

    Returns a dict: ``format``, ``files``, ``units``, ``voxel_um``, ``box_um`` (lo + hi), ``voxels``
    (nx, ny, nz), ``n_triangles``, ``mesh_volume_um3`` (enclosed, by the divergence theorem),
    ``solid_volume_um3`` and ``svf_exact`` (exact, for the periodic tile), ``voxel_solid_fraction``,
    ``wall_s``.
    """
    from ..device import resolve_device
    from ..progress import Progress
    from ..results import Result, load_result

    from ..safety import check_outputs

    t0 = time.perf_counter()
    path = Path(path)
    fmt = _format(path, format)
    if units not in UNITS:
        raise BadInputError(f'unknown units "{units}"; allowed: {", ".join(UNITS)}', key="--units")
    check_export_numbers(voxel_um, box_um, substrate_um, slab_mb)
    inputs = [getattr(result, "path", None)] if isinstance(result, Result) else [result]
    check_outputs([(p, "-o") for p in planned_files(path, fmt, split, ascii)], inputs)
    if not isinstance(result, Result):
        result = load_result(result)
    solids = from_result(result)
    mesh = fmt in MESH_FORMATS
    if not voxel_um:
        try:
            voxel_um = float(result.scene["output"]["voxel_um"])
        except (KeyError, TypeError):
            voxel_um = 0.0
    voxel = voxel_um * 1e-6 if voxel_um else solids.min_diameter / (8 if mesh else 4)
    box = None
    if box_um is not None:
        if len(box_um) != 6:
            raise BadInputError(f"the box needs 6 numbers x0,y0,z0,x1,y1,z1 in µm (got {list(box_um)})",
                                key="--box-um")
        box = tuple(float(v) * 1e-6 for v in box_um)
    grid = make_grid(solids, voxel, box, substrate_um * 1e-6)
    if max(grid.nodes) > MAX_GRID_NODES_PER_AXIS or grid.n_voxels > 2**50:
        raise BadInputError(f"a grid of {grid.n[0]:.3g} × {grid.n[1]:.3g} × {grid.n[2]:.3g} voxels of {grid.h * 1e6:.4g} µm "
                            "is beyond what can be written; use a larger --voxel-um or a smaller --box-um",
                            key="--voxel-um")
    if not mesh and fmt != "xdmf":
        free = shutil.disk_usage(path.parent if str(path.parent) else ".").free
        if grid.n_voxels > free:
            raise BadInputError(f"the volume needs {grid.n_voxels / 1e9:.3g} GB ({grid.n[0]}×{grid.n[1]}×"
                                f"{grid.n[2]} voxels of {grid.h * 1e6:.4g} µm) but {free / 1e9:.3g} GB are free; "
                                "use a larger --voxel-um or a --box-um", file=str(path))
    dev = resolve_device(device)
    field = SDFField(solids, grid, dev, periodic=periodic, substrate=substrate_um > 0)
    groups = [(lab, LABELS[lab]) for lab in solids.labels_present()] if split else [(None, "solid")]
    if split and substrate_um > 0:
        groups.append((4, LABELS[4]))
    per_slab = field.layers_per_slab(int(slab_mb * 2**20))
    n_layers = grid.nodes[2]
    n_slabs = len(list(slabs(n_layers, per_slab)))
    scale = UNITS[units]
    report = {"format": fmt, "files": [], "units": units, "voxel_um": grid.h * 1e6,
              "box_um": [v * 1e6 for v in grid.lo] + [v * 1e6 for v in grid.hi], "voxels": list(grid.n),
              "periodic": periodic, "substrate_um": substrate_um, "split": split,
              "n_primitives": field.n_primitives, "device": dev}

    def slab_field(k0, nk, lab):
        return field.slab(k0, nk, label=lab, solids=lab != 4,
                          substrate=substrate_um > 0 and lab in (None, 4))

    bar = Progress(n_slabs * (len(groups) if mesh else 1), "slab", enabled=progress, desc=f"export {fmt}")
    writers = []
    try:
        if mesh:
            tri_count, mesh_vol = 0, {}
            for lab, name in groups:
                w = _mesh_writer(writers, path, fmt, name, split, ascii)
                w.begin_solid(name)
                vol = 0.0
                for k0, nk, _ in slabs(n_layers, per_slab):
                    g, faces = marching_cubes(slab_field(k0, nk, lab))
                    bar.update(1)
                    if not len(faces):
                        continue
                    g[:, 2] += k0
                    verts = grid.to_metres(g)
                    tri = verts[faces]
                    vol += float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)
                    if hasattr(w, "add_indexed"):
                        w.add_indexed(verts * scale, faces)
                    else:
                        w.add((tri * scale).astype(np.float32))
                    tri_count += len(faces)
                mesh_vol[name] = vol * 1e18
            report["n_triangles"] = tri_count
            report["mesh_volume_um3"] = sum(mesh_vol.values())
            if split:
                report["mesh_volume_by_solid_um3"] = mesh_vol
        else:
            labels = {lab: name for lab, name in groups if lab is not None} if split else {1: "solid"}
            w = _VOXEL(fmt)(path, grid, scale, units, labels)
            writers.append(w)
            solid_count = 0
            for vol in voxel_layers(field, slab_field, per_slab, groups):
                bar.update(1)
                if len(vol):
                    w.add(vol)
                    solid_count += int(np.count_nonzero(vol))
            report["voxel_solid_fraction"] = solid_count / grid.n_voxels
        for w in writers:
            w.commit()
    except BaseException:
        for w in writers:
            w.abort()
        raise
    finally:
        bar.close()
    for w in writers:
        report["files"].extend(getattr(w, "files", [str(w.path)]))
    tile = abs(grid.n[1] * grid.h - solids.domain[1]) <= 1e-9 * solids.domain[1]  # y spans Ly exactly
    report["periodic_tile_exact"] = box is None and periodic and tile
    if report["periodic_tile_exact"]:
        v = sum(solids.volume.values()) + grid.n[0] * grid.n[1] * grid.h**2 * substrate_um * 1e-6
        report["solid_volume_um3"] = v * 1e18
        report["svf_exact"] = v / (grid.n_voxels * grid.h**3)
    report["wall_s"] = time.perf_counter() - t0
    return report


def _VOXEL(fmt):
    from .writers import VOXEL_WRITERS

    if fmt == "tiff":
        try:
            import tifffile  # noqa: F401
        except ImportError:
            raise BadInputError("TIFF export needs tifffile: pip install 'warpfiber[export]'") from None
    return VOXEL_WRITERS[fmt]


def _mesh_writer(writers, path: Path, fmt: str, name: str, split: bool, ascii: bool):
    """The writer for one solid: a new file per solid when split (``NAME_fibers.stl``), except ASCII
    STL, whose named solids share one file."""
    from .writers import STLWriter, TrimeshWriter

    if fmt == "stl" and ascii and writers:
        return writers[0]
    target = path.with_name(f"{path.stem}_{name}{path.suffix}") if split and not (fmt == "stl" and ascii) else path
    w = STLWriter(target, ascii=ascii, header=f"warpfiber {name}") if fmt == "stl" else TrimeshWriter(target, fmt)
    writers.append(w)
    return w
