"""The voxel image of a medium: made from a result (the export's distance field) or read from a file.

One type, :class:`VoxelImage`, feeds every voxel-based measurement (``analyze``'s pore sizes, the
flow solve): a boolean array ``solid`` of shape (nz, ny, nx) in C order, z the through-plane
direction (pages of a TIFF stack), cubic voxels of side ``voxel_m``, periodic in x and y.

Files read (nonzero = solid):
- ``.tif``/``.tiff``: a multi-page stack, one page per z slice (tifffile, the ``export`` extra);
- ``.vti``: VTK XML ImageData, the first cell (else point) array: ascii, base64 binary or appended raw,
  uncompressed or zlib-compressed (ParaView's default); the spacing's units from export's comment, else
  metres below 1e-3 and µm above;
- ``.raw`` with its ``FILE.raw.json`` sidecar (``shape_zyx``, ``dtype``, ``voxel_size``, ``units``), as
  ``export`` writes it;
- ``.xdmf`` (its ``FILE.xdmf.h5``) or an HDF5 file with a 3-D dataset (``/solid`` preferred).
The voxel size comes from the file's metadata (``export``'s files carry it); ``voxel_um`` overrides it
and is required where a file has none.
"""

from __future__ import annotations

import base64
import json
import math
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import BadInputError

IMAGE_SUFFIXES = (".tif", ".tiff", ".vti", ".raw", ".xdmf", ".h5", ".hdf5")
UNIT_SCALE = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "nm": 1e-9}
#: Refused up front above this (a voxel image this large needs tens of GB in any analysis).
MAX_VOXELS = 2_000_000_000


@dataclass(frozen=True)
class VoxelImage:
    """``solid`` (nz, ny, nx) bool, z through the medium; voxels of side ``voxel_m`` (m); ``origin_m``
    (x, y, z) of the first voxel's low corner; ``source`` (a file or a result); ``periodic_xy`` (the
    image is one periodic tile); ``meta`` (what the source said: the mat's fibre diameter, etc.)."""

    solid: np.ndarray
    voxel_m: float
    origin_m: tuple = (0.0, 0.0, 0.0)
    source: str = ""
    periodic_xy: bool = True
    meta: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple:
        return tuple(self.solid.shape)

    @property
    def svf(self) -> float:
        return float(np.count_nonzero(self.solid)) / max(1, self.solid.size)

    @property
    def thickness_m(self) -> float:
        return self.solid.shape[0] * self.voxel_m

    def crop_z(self, k0: int, k1: int) -> "VoxelImage":
        """The layers k0 … k1−1 (through-plane)."""
        o = (self.origin_m[0], self.origin_m[1], self.origin_m[2] + k0 * self.voxel_m)
        return VoxelImage(self.solid[k0:k1], self.voxel_m, o, self.source, self.periodic_xy, dict(self.meta))


def _check_voxel(voxel_um, key: str = "--voxel-um") -> float | None:
    if voxel_um is None:
        return None
    v = float(voxel_um)
    if not (math.isfinite(v) and 1e-4 <= v <= 1e4):
        raise BadInputError(f"the voxel size must be from 0.0001 to 10000 µm (got {voxel_um})", key=key)
    return v * 1e-6


def from_result(result, voxel_um: float | None = None, device: str = "cpu", z_top_m: float | None = None,
                default_per_diameter: float = 4.0, slab_mb: float = 256.0) -> VoxelImage:
    """Voxelize a mat or dust result over its periodic tile [0, Lx] × [0, Ly] × [0, z_top].

    ``voxel_um`` default: the thinnest solid's diameter / ``default_per_diameter`` (adjusted by less
    than half a voxel so whole voxels span Lx). ``z_top_m`` default: the highest solid point. A voxel is
    solid when its centre is inside a solid (the export's signed-distance field)."""
    from .device import resolve_device
    from .export.field import SDFField, make_grid, voxel_layers
    from .export.solids import from_result as solids_of

    solids = solids_of(result)
    if not len(solids.r):
        raise BadInputError("the result holds no solids to voxelize", file=str(getattr(result, "path", "") or ""))
    voxel = _check_voxel(voxel_um) or solids.min_diameter / default_per_diameter
    grid = make_grid(solids, voxel)
    top = solids.top if z_top_m is None else float(z_top_m)
    nz = max(1, int(round(top / grid.h)))
    grid = type(grid)(grid.lo[:2] + (0.0,), grid.h, (grid.n[0], grid.n[1], nz))
    _check_size(grid.n[0] * grid.n[1] * nz, grid.h, "--voxel-um")
    dev = resolve_device(device)
    sdf = SDFField(solids, grid, dev, periodic=True, substrate=False)
    per_slab = sdf.layers_per_slab(int(slab_mb * 2**20))
    layers = list(voxel_layers(sdf, lambda k0, nk, lab: sdf.slab(k0, nk, substrate=False), per_slab, [(None, "solid")]))
    solid = np.concatenate(layers, axis=0).astype(bool)
    meta = {"fiber_diameter_m": solids.min_diameter, "domain_m": list(solids.domain),
            "solid_volume_m3": float(sum(solids.volume.values()))}
    return VoxelImage(solid, grid.h, (0.0, 0.0, 0.0), str(getattr(result, "path", "") or "result"), True, meta)


def _check_size(n_voxels: int, h: float, key: str):
    if n_voxels > MAX_VOXELS:
        raise BadInputError(f"the image would hold {n_voxels:.3g} voxels of {h * 1e6:.4g} µm (at most "
                            f"{MAX_VOXELS:.3g}); use a larger --voxel-um", key=key)


def read_image(path, voxel_um: float | None = None) -> VoxelImage:
    """Read a voxel image file (see the module docstring); nonzero voxels are solid."""
    from .safety import check_input_file

    path = Path(path)
    check_input_file(path, "voxel image")
    suffix = path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise BadInputError(f'unknown voxel image type "{path.suffix}"; allowed: {", ".join(IMAGE_SUFFIXES)}',
                            file=str(path))
    try:
        if suffix in (".tif", ".tiff"):
            arr, h, origin = _read_tiff(path)
        elif suffix == ".vti":
            arr, h, origin = _read_vti(path)
        elif suffix == ".raw":
            arr, h, origin = _read_raw(path)
        else:
            arr, h, origin = _read_hdf5(path)
    except BadInputError:
        raise
    except (OSError, ValueError, KeyError, zlib.error) as e:
        raise BadInputError(f"cannot read the voxel image: {e}", file=str(path)) from None
    given = _check_voxel(voxel_um)
    h = given or h
    if not h:
        raise BadInputError("the image does not say its voxel size; give --voxel-um", file=str(path),
                            key="--voxel-um")
    if arr.ndim != 3 or min(arr.shape) < 1:
        raise BadInputError(f"a voxel image must be 3-D (got shape {arr.shape})", file=str(path))
    _check_size(arr.size, h, "--voxel-um")
    return VoxelImage(np.ascontiguousarray(arr != 0), float(h), tuple(origin), str(path), True, {})


def _units_scale(units, where) -> float:
    u = str(units or "um").strip()
    if u not in UNIT_SCALE:
        raise BadInputError(f'unknown units "{u}"; allowed: {", ".join(UNIT_SCALE)}', file=str(where))
    return UNIT_SCALE[u]


def _meta_h(meta: dict, where) -> tuple[float | None, tuple]:
    """(voxel size m, origin m) from export's metadata dict (``voxel_size``, ``units``, ``origin_xyz``)."""
    if not meta or "voxel_size" not in meta:
        return None, (0.0, 0.0, 0.0)
    s = _units_scale(meta.get("units"), where)
    origin = tuple(float(v) * s for v in meta.get("origin_xyz", (0.0, 0.0, 0.0)))
    return float(meta["voxel_size"]) * s, origin


def _read_tiff(path: Path):
    try:
        import tifffile
    except ImportError:
        raise BadInputError("reading TIFF stacks needs tifffile: pip install 'warpfiber[export]'") from None
    with tifffile.TiffFile(path) as tf:
        arr = tf.asarray()
        desc = tf.pages[0].description if len(tf.pages) else ""
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim == 4 and arr.shape[-1] in (3, 4):  # RGB(A) pages: any channel nonzero
        arr = arr.max(axis=-1)
    try:
        meta = json.loads(desc) if desc else {}
    except ValueError:
        meta = {}
    h, origin = _meta_h(meta if isinstance(meta, dict) else {}, path)
    return arr, h, origin


_VTK_TYPES = {"Int8": "i1", "UInt8": "u1", "Int16": "<i2", "UInt16": "<u2", "Int32": "<i4", "UInt32": "<u4",
              "Int64": "<i8", "UInt64": "<u8", "Float32": "<f4", "Float64": "<f8"}


def _attr(tag: str, name: str, default=None):
    m = re.search(rf'\b{name}="([^"]*)"', tag)
    return m.group(1) if m else default


def _read_vti(path: Path):
    data = path.read_bytes()
    cut = data.find(b"<AppendedData")
    head = data[:cut if cut >= 0 else len(data)].decode("utf-8", "replace")
    vtk = re.search(r"<VTKFile[^>]*>", head)
    img = re.search(r"<ImageData[^>]*>", head)
    if not vtk or not img or _attr(vtk.group(0), "type") != "ImageData":
        raise BadInputError("not a VTK XML ImageData file", file=str(path))
    if _attr(vtk.group(0), "byte_order", "LittleEndian") != "LittleEndian":
        raise BadInputError("big-endian VTI files are not supported; write it little-endian", file=str(path))
    htype = "<u8" if _attr(vtk.group(0), "header_type", "UInt32") == "UInt64" else "<u4"
    compressor = _attr(vtk.group(0), "compressor")
    if compressor and "ZLib" not in compressor:
        raise BadInputError(f"VTI compressor {compressor} is not supported (uncompressed or zlib)", file=str(path))
    ext = [int(v) for v in _attr(img.group(0), "WholeExtent").split()]
    spacing = [float(v) for v in (_attr(img.group(0), "Spacing") or "0 0 0").split()]
    origin = tuple(float(v) for v in (_attr(img.group(0), "Origin") or "0 0 0").split())
    npts = [ext[1] - ext[0] + 1, ext[3] - ext[2] + 1, ext[5] - ext[4] + 1]
    ncell = [max(1, n - 1) for n in npts]
    section = re.search(r"<CellData[^>]*>(.*?)</CellData>", head, re.S)
    dims = ncell
    if not section or "<DataArray" not in section.group(1):
        section, dims = re.search(r"<PointData[^>]*>(.*?)</PointData>", head, re.S), npts
    if not section:
        raise BadInputError("the VTI file holds no cell or point data array", file=str(path))
    arr_tag = re.search(r"<DataArray[^>]*>", section.group(1))
    tag = arr_tag.group(0)
    dtype = np.dtype(_VTK_TYPES.get(_attr(tag, "type"), "u1"))
    fmt = _attr(tag, "format", "ascii")
    n = int(np.prod(dims)) * int(_attr(tag, "NumberOfComponents", "1"))
    if fmt == "ascii":
        body = section.group(1)[arr_tag.end():].split("</DataArray>")[0]
        vals = np.array(body.split(), dtype=np.float64)
    elif fmt == "binary":
        body = section.group(1)[arr_tag.end():].split("</DataArray>")[0].strip().encode()
        vals = _vtk_block(base64.b64decode(body), htype, dtype, compressor, b64=True, raw=body)
    else:  # appended
        if cut < 0:
            raise BadInputError("the VTI file says appended data but has no AppendedData section", file=str(path))
        enc = _attr(data[cut:cut + 200].decode("ascii", "replace"), "encoding", "raw")
        start = data.index(b"_", cut) + 1 + int(_attr(tag, "offset", "0"))
        if enc == "base64":
            body = data[start:data.index(b"<", start)].strip()
            vals = _vtk_block(base64.b64decode(body), htype, dtype, compressor, b64=True, raw=body)
        else:
            vals = _vtk_block(data[start:], htype, dtype, compressor)
    vals = np.asarray(vals)[:n]
    if vals.size < n:
        raise BadInputError(f"the VTI array holds {vals.size} values, its extent needs {n}", file=str(path))
    ncomp = n // int(np.prod(dims))
    arr = vals.reshape(dims[2], dims[1], dims[0], ncomp).max(axis=-1)
    h = spacing[0] if spacing and spacing[0] > 0 else None
    if h and not (abs(spacing[1] - h) <= 1e-6 * h and abs(spacing[2] - h) <= 1e-6 * h):
        raise BadInputError(f"the voxels must be cubic (spacing {spacing})", file=str(path))
    # VTK has no units: export's files say theirs in a comment; otherwise a spacing below 1e-3 is taken
    # as metres and anything larger as µm (give --voxel-um where neither holds)
    u = re.search(r'<!--\s*warpfiber units="([^"]+)"', head)
    scale = _units_scale(u.group(1), path) if u else (1.0 if h and h < 1e-3 else 1e-6)
    return arr, (h * scale if h else None), tuple(o * scale for o in origin)


def _vtk_block(buf: bytes, htype: str, dtype: np.dtype, compressor, b64: bool = False, raw: bytes = b""):
    """One VTK data array: a header (byte count, or the zlib block table) then the values."""
    hs = np.dtype(htype).itemsize
    if not compressor:
        nbytes = int(np.frombuffer(buf[:hs], dtype=htype)[0])
        return np.frombuffer(buf[hs:hs + nbytes], dtype=dtype)
    if b64:  # base64 + zlib: the header is encoded separately from the blocks
        nb = int(np.frombuffer(base64.b64decode(raw[:8 if hs == 4 else 16])[:hs], dtype=htype)[0])
        hlen = (3 + nb) * hs
        hb = 4 * math.ceil(hlen / 3)
        header = np.frombuffer(base64.b64decode(raw[:hb])[:hlen], dtype=htype)
        buf = base64.b64decode(raw[hb:])
        off = 0
    else:
        nb = int(np.frombuffer(buf[:hs], dtype=htype)[0])
        header = np.frombuffer(buf[:(3 + nb) * hs], dtype=htype)
        off = (3 + nb) * hs
    out = []
    for size in header[3:3 + nb]:
        out.append(zlib.decompress(buf[off:off + int(size)]))
        off += int(size)
    return np.frombuffer(b"".join(out), dtype=dtype)


def _read_raw(path: Path):
    side = path.with_name(path.name + ".json")
    if not side.is_file():
        raise BadInputError(f"a .raw image needs its sidecar {side.name} (shape_zyx, dtype, voxel_size, units)",
                            file=str(path))
    try:
        meta = json.loads(side.read_text())
        shape = [int(v) for v in meta["shape_zyx"]]
        dtype = np.dtype(meta.get("dtype", "uint8"))
    except (ValueError, KeyError, TypeError) as e:
        raise BadInputError(f"the sidecar must hold shape_zyx [nz, ny, nx] and dtype ({e})", file=str(side)) from None
    need = int(np.prod(shape)) * dtype.itemsize
    if path.stat().st_size != need:
        raise BadInputError(f"the file holds {path.stat().st_size} bytes; shape {shape} of {dtype} needs {need}",
                            file=str(path))
    arr = np.fromfile(path, dtype=dtype).reshape(shape)
    h, origin = _meta_h(meta, side)
    return arr, h, origin


def _read_hdf5(path: Path):
    import h5py

    from .export.writers import xdmf_sidecar

    target = xdmf_sidecar(path) if path.suffix.lower() == ".xdmf" else path
    if not target.is_file():
        raise BadInputError(f"the XDMF file's data {target.name} is missing", file=str(path))
    with h5py.File(target, "r") as f:
        name = "solid" if "solid" in f else next((k for k in f if isinstance(f[k], h5py.Dataset) and f[k].ndim == 3), None)
        if name is None:
            raise BadInputError("the HDF5 file has no 3-D dataset (a voxel image: /solid, z y x)", file=str(target))
        ds = f[name]
        arr = ds[()]
        meta = {}
        for k, v in ds.attrs.items():
            if isinstance(v, bytes):
                v = v.decode()
            if isinstance(v, str):
                try:
                    v = json.loads(v)
                except ValueError:
                    pass
            meta[k] = v
    h, origin = _meta_h(meta, target)
    return arr, h, origin


def is_result_file(path) -> bool:
    """A warpfiber result (HDF5 with a summary), not a voxel image."""
    path = Path(path)
    if path.suffix.lower() not in (".h5", ".hdf5"):
        return False
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return "solid" not in f and "summary" in f and "scene" in f
    except OSError:
        return False


def result_of(obj, what: str):
    """The deposit :class:`~warpfiber.Result` behind ``obj`` (a Result, or a result file, loaded), or
    None where ``obj`` is a :class:`VoxelImage` or a voxel image file; a result without solids (a jet)
    is BadInputError saying it has nothing to ``what``."""
    from .results import Result, load_result
    from .safety import check_input_file

    if isinstance(obj, VoxelImage):
        return None
    if not isinstance(obj, Result):
        path = check_input_file(obj, "result or voxel image")
        if not is_result_file(path):
            return None
        obj = load_result(path)
    s = obj.summary
    if s.get("kind") not in ("mat", "dust", "process") or "beads/position_m" not in obj.arrays:
        raise BadInputError(f"a {s.get('kind', 'result')} result has no solids to {what} (mats and dust cakes do)",
                            file=str(getattr(obj, "path", "") or ""))
    return obj
