"""File writers for surface meshes and voxel volumes, fed slab by slab.

STL (binary and ASCII) and the voxel formats are streamed: memory stays at one slab whatever the
size of the export (trimesh, which writes OBJ and PLY here, holds the whole mesh; STL is the format
for very large surfaces). Every writer writes temporary files beside the targets and renames them
only when complete (:meth:`commit`); :meth:`abort` removes them, so a failed export loses nothing
and leaves no truncated file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..safety import temp_beside


class _Atomic:
    """Temporary files next to their targets; renamed on commit, removed on abort."""

    def __init__(self, *targets):
        self.targets = [Path(t) for t in targets]
        self.tmps = [temp_beside(t) for t in self.targets]

    def commit(self):
        for tmp, t in zip(self.tmps, self.targets):
            os.replace(tmp, t)
        self.tmps = []

    def abort(self):
        for tmp in self.tmps:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        self.tmps = []


# ---------------------------------------------------------------- surface meshes

def triangle_normals(tri: np.ndarray) -> np.ndarray:
    """Unit normals of triangles (T, 3, 3), right-handed (outward for our counter-clockwise faces)."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


class STLWriter:
    """Binary or ASCII STL, streamed. ASCII files may hold several named solids in sequence
    (:meth:`begin_solid`), the way snappyHexMesh reads regions from one file."""

    def __init__(self, path, ascii: bool = False, header: str = "warpfiber"):
        self.path, self.ascii = Path(path), ascii
        self._atomic = _Atomic(self.path)
        self._f = open(self._atomic.tmps[0], "w" if ascii else "wb")
        self.count = 0
        self._solid = None
        if not ascii:
            self._f.write(header.encode()[:80].ljust(80, b" "))
            self._f.write(np.uint32(0).tobytes())

    def begin_solid(self, name: str):
        if self.ascii:
            self.end_solid()
            self._f.write(f"solid {name}\n")
            self._solid = name

    def end_solid(self):
        if self.ascii and self._solid is not None:
            self._f.write(f"endsolid {self._solid}\n")
            self._solid = None

    def add(self, tri: np.ndarray):
        """Append triangles (T, 3, 3) in output units."""
        if not len(tri):
            return
        n = triangle_normals(tri)
        if self.ascii:
            if self._solid is None:
                self.begin_solid("solid")
            rows = np.concatenate([n[:, None, :], tri], axis=1).reshape(-1, 12)
            fmt = ("facet normal %.7e %.7e %.7e\n outer loop\n  vertex %.9e %.9e %.9e\n"
                   "  vertex %.9e %.9e %.9e\n  vertex %.9e %.9e %.9e\n endloop\nendfacet\n")
            self._f.write("".join(fmt % tuple(r) for r in rows))
        else:
            rec = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            rec["n"], rec["v"] = n, tri
            self._f.write(rec.tobytes())
        self.count += len(tri)

    def commit(self):
        self.end_solid()
        if not self.ascii:
            self._f.seek(80)
            self._f.write(np.uint32(self.count).tobytes())
        self._f.close()
        self._atomic.commit()

    def abort(self):
        self._f.close()
        self._atomic.abort()


class TrimeshWriter:
    """OBJ or PLY through trimesh: the slabs' triangles are collected, vertices welded (the layer
    two slabs share gives bit-identical vertices) and written once."""

    def __init__(self, path, file_type: str):
        self.path, self.file_type = Path(path), file_type
        self._v, self._f, self._nv, self.count = [], [], 0, 0

    def begin_solid(self, name):
        pass

    def add_indexed(self, verts: np.ndarray, faces: np.ndarray):
        self._v.append(verts)
        self._f.append(faces + self._nv)
        self._nv += len(verts)
        self.count += len(faces)

    def commit(self):
        import trimesh

        v = np.concatenate(self._v) if self._v else np.zeros((0, 3))
        f = np.concatenate(self._f) if self._f else np.zeros((0, 3), dtype=np.int64)
        mesh = trimesh.Trimesh(v, f, process=True)  # process: merge the shared-layer duplicates
        atomic = _Atomic(self.path)
        try:
            mesh.export(atomic.tmps[0], file_type=self.file_type)
            atomic.commit()
        except BaseException:
            atomic.abort()
            raise

    def abort(self):
        self._v, self._f = [], []


# ---------------------------------------------------------------- voxel volumes
# All voxel writers take z slices in order (uint8, shape (layers, ny, nx), x fastest): the order of
# VTK ImageData, raw C order [z][y][x], one TIFF page per z, and the HDF5 dataset (nz, ny, nx).

class VoxelWriter:
    def __init__(self, grid, units_scale: float, units: str, labels: dict):
        self.grid, self.scale, self.units, self.labels = grid, units_scale, units, labels
        self.written = 0

    def _meta(self):
        g = self.grid
        return {"shape_zyx": [g.n[2], g.n[1], g.n[0]], "order": "C order [z][y][x] (x fastest)",
                "dtype": "uint8", "voxel_size": g.h * self.scale, "origin_xyz": [o * self.scale for o in g.lo],
                "units": self.units, "values": {"0": "void", **{str(k): v for k, v in self.labels.items()}},
                "voxel_centre_formula": "origin + (index + 0.5) * voxel_size"}


class RawWriter(VoxelWriter):
    """``FILE.raw`` (uint8, C order [z][y][x]) and ``FILE.raw.json`` (shape, voxel size, origin, units)."""

    def __init__(self, path, grid, units_scale, units, labels):
        super().__init__(grid, units_scale, units, labels)
        self.path = Path(path)
        self.sidecar = raw_sidecar(self.path)
        self._atomic = _Atomic(self.path, self.sidecar)
        self._f = open(self._atomic.tmps[0], "wb")
        self.files = [str(self.path), str(self.sidecar)]

    def add(self, layers):
        self._f.write(np.ascontiguousarray(layers, dtype=np.uint8).tobytes())
        self.written += len(layers)

    def commit(self):
        self._f.close()
        Path(self._atomic.tmps[1]).write_text(json.dumps(self._meta(), indent=1))
        self._atomic.commit()

    def abort(self):
        self._f.close()
        self._atomic.abort()


class VTIWriter(VoxelWriter):
    """VTK XML ImageData (.vti): the voxels as cells, CellData ``solid`` (UInt8), appended raw."""

    def __init__(self, path, grid, units_scale, units, labels):
        super().__init__(grid, units_scale, units, labels)
        self.path = Path(path)
        self._atomic = _Atomic(self.path)
        self._f = open(self._atomic.tmps[0], "wb")
        self.files = [str(self.path)]
        g, s = grid, units_scale
        ext = f"0 {g.n[0]} 0 {g.n[1]} 0 {g.n[2]}"
        head = (
            '<?xml version="1.0"?>\n'
            '<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" header_type="UInt64">\n'
            f'  <!-- warpfiber units="{units}" (Origin and Spacing) -->\n'
            f'  <ImageData WholeExtent="{ext}" Origin="{g.lo[0] * s:.12g} {g.lo[1] * s:.12g} {g.lo[2] * s:.12g}" '
            f'Spacing="{g.h * s:.12g} {g.h * s:.12g} {g.h * s:.12g}">\n'
            f'    <Piece Extent="{ext}">\n'
            '      <CellData Scalars="solid">\n'
            '        <DataArray type="UInt8" Name="solid" format="appended" offset="0"/>\n'
            '      </CellData>\n'
            '    </Piece>\n'
            '  </ImageData>\n'
            '  <AppendedData encoding="raw">\n   _'
        )
        self._f.write(head.encode())
        self._f.write(np.uint64(g.n_voxels).tobytes())

    def add(self, layers):
        self._f.write(np.ascontiguousarray(layers, dtype=np.uint8).tobytes())
        self.written += len(layers)

    def commit(self):
        self._f.write(b"\n  </AppendedData>\n</VTKFile>\n")
        self._f.close()
        self._atomic.commit()

    def abort(self):
        self._f.close()
        self._atomic.abort()


def xdmf_sidecar(path) -> Path:
    """The heavy-data file of ``FILE.xdmf``: ``FILE.xdmf.h5``. Never ``FILE.h5``, which is what the
    result being exported is usually called (``warpfiber export ps.h5 -o ps.xdmf``)."""
    path = Path(path)
    return path.with_name(path.name + ".h5")


def raw_sidecar(path) -> Path:
    """The metadata file of ``FILE.raw``: ``FILE.raw.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


class XDMFWriter(VoxelWriter):
    """HDF5 dataset ``/solid`` (nz, ny, nx) uint8, chunked and compressed, in ``FILE.xdmf.h5``, and the
    XDMF file ParaView opens (3DCoRectMesh, voxels as cells)."""

    def __init__(self, path, grid, units_scale, units, labels):
        import h5py

        super().__init__(grid, units_scale, units, labels)
        self.path = Path(path)
        self.h5path = xdmf_sidecar(self.path)
        self._atomic = _Atomic(self.path, self.h5path)
        g = grid
        self._h5 = h5py.File(self._atomic.tmps[1], "w")
        chunk = (1, min(g.n[1], 512), min(g.n[0], 512))
        self._ds = self._h5.create_dataset("solid", shape=(g.n[2], g.n[1], g.n[0]), dtype="u1",
                                           chunks=chunk, compression="gzip", compression_opts=1)
        for k, v in self._meta().items():
            self._ds.attrs[k] = json.dumps(v) if not isinstance(v, (str, float, int)) else v
        self.files = [str(self.path), str(self.h5path)]

    def add(self, layers):
        self._ds[self.written:self.written + len(layers)] = layers
        self.written += len(layers)

    def commit(self):
        self._h5.close()
        g, s = self.grid, self.scale
        nz, ny, nx = g.n[2], g.n[1], g.n[0]
        xml = f"""<?xml version="1.0" ?>
<Xdmf Version="3.0">
 <Domain>
  <Grid Name="warpfiber" GridType="Uniform">
   <Topology TopologyType="3DCoRectMesh" Dimensions="{nz + 1} {ny + 1} {nx + 1}"/>
   <Geometry GeometryType="ORIGIN_DXDYDZ">
    <DataItem Dimensions="3" Format="XML">{g.lo[2] * s:.12g} {g.lo[1] * s:.12g} {g.lo[0] * s:.12g}</DataItem>
    <DataItem Dimensions="3" Format="XML">{g.h * s:.12g} {g.h * s:.12g} {g.h * s:.12g}</DataItem>
   </Geometry>
   <Attribute Name="solid" AttributeType="Scalar" Center="Cell">
    <DataItem Dimensions="{nz} {ny} {nx}" NumberType="UChar" Precision="1" Format="HDF">{self.h5path.name}:/solid</DataItem>
   </Attribute>
  </Grid>
 </Domain>
</Xdmf>
"""
        Path(self._atomic.tmps[0]).write_text(xml)
        self._atomic.commit()

    def abort(self):
        try:
            self._h5.close()
        except Exception:
            pass
        self._atomic.abort()


class TIFFWriter(VoxelWriter):
    """A multi-page (Big)TIFF, one uint8 page per z slice, through tifffile (optional extra)."""

    def __init__(self, path, grid, units_scale, units, labels):
        import tifffile

        super().__init__(grid, units_scale, units, labels)
        self.path = Path(path)
        self._atomic = _Atomic(self.path)
        self._tw = tifffile.TiffWriter(self._atomic.tmps[0], bigtiff=grid.n_voxels > 2**31)
        self._desc = json.dumps(self._meta())
        self.files = [str(self.path)]

    def add(self, layers):
        for page in layers:
            self._tw.write(np.ascontiguousarray(page, dtype=np.uint8), contiguous=True,
                           description=self._desc if self.written == 0 else None)
            self.written += 1

    def commit(self):
        self._tw.close()
        self._atomic.commit()

    def abort(self):
        self._tw.close()
        self._atomic.abort()


VOXEL_WRITERS = {"raw": RawWriter, "vti": VTIWriter, "xdmf": XDMFWriter, "tiff": TIFFWriter}
