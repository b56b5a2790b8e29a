"""The frozen deposit: fixed-capacity bead storage on the device, its hash grid and height map."""

from __future__ import annotations

import math

import numpy as np

from ..analysis.structure import height_map_cells
from ..device import init_warp
from ..kernels.contact import FrozenDeposit, FrozenSpheres, measure_overlap
from ..kernels.deposit import freeze_chain
from ..kernels.heightmap import raster_height, raster_spheres
from ..kernels.spheres import drop_on_capsules, drop_on_spheres, sphere_overlap


class Deposit:
    """Frozen beads (capsule elements) and frozen spheres (spacers) of a periodic domain ``lx × ly``
    (m), on ``device``.

    Capacity grows (arrays reallocated and copied) instead of truncating. ``query_radius`` (m) is
    the reach of a contact query: mobile segment length + both radii + frozen segment length.
    The height map has square cells of ``hcell`` (m) covering the domain exactly in x and y.
    """

    def __init__(self, lx: float, ly: float, capacity: int, query_radius: float, hcell: float, device: str):
        wp = init_warp()
        self.wp = wp
        self.lx, self.ly, self.device = lx, ly, device
        self.query_radius = query_radius
        if query_radius >= 0.5 * min(lx, ly):
            raise ValueError("contact query radius must be under half the domain size")
        self.n = 0
        self.n_bodies = 0
        #: changes whenever the frozen beads or their grid change (contact lists built before are stale)
        self.version = 0
        self._alloc(max(16, capacity))
        # hash grid: cells of the query radius; dims only set the hash table size
        self.cell = query_radius  # measured: half this cell size is 3x slower on the CPU
        self.grid = wp.HashGrid(128, 128, 64, device=device, dtype=wp.float64)
        self.nx, self.ny, self.hcell = height_map_cells(lx, ly, hcell)
        self.hmap = wp.zeros((self.nx, self.ny), dtype=wp.float32, device=device)
        # frozen spheres larger than the contact reach (spacers): their own arrays and hash grid
        # (cells of the sphere query radius = query_radius + the largest sphere radius, held with
        # the count in device scalars so a captured graph stays valid as spheres are added); a
        # loop over all of them was O(beads × spheres) a step: 5× the time of a 10 µm spacer mat
        self.n_sp = 0
        self.n_sp_dev = wp.zeros(1, dtype=wp.int32, device=device)
        self.sp_query = 0.0
        self.sp_query_dev = wp.zeros(1, dtype=wp.float64, device=device)
        self.sp_grid = wp.HashGrid(64, 64, 16, device=device, dtype=wp.float64)
        self._alloc_spheres(16)

    def _alloc(self, cap: int):
        wp = self.wp
        self.version += 1
        old = None
        if hasattr(self, "x"):
            old = (self.x, self.w, self.next, self.r, self.body)
        self.capacity = cap
        self.x = wp.zeros(cap, dtype=wp.vec3d, device=self.device)
        self.w = wp.zeros(cap, dtype=wp.vec3d, device=self.device)
        self.next = wp.full(cap, -1, dtype=wp.int32, device=self.device)
        self.r = wp.zeros(cap, dtype=wp.float64, device=self.device)
        self.body = wp.full(cap, -1, dtype=wp.int32, device=self.device)
        if old is not None and self.n:
            for new, o in zip((self.x, self.w, self.next, self.r, self.body), old):
                wp.copy(new, o, count=self.n)

    def _alloc_spheres(self, cap: int):
        wp = self.wp
        old = (self.sp_x, self.sp_r) if hasattr(self, "sp_x") else None
        self.sp_capacity = cap
        self.sp_x = wp.zeros(cap, dtype=wp.vec3d, device=self.device)
        self.sp_r = wp.zeros(cap, dtype=wp.float64, device=self.device)
        if old is not None and self.n_sp:
            for new, o in zip((self.sp_x, self.sp_r), old):
                wp.copy(new, o, count=self.n_sp)

    def view(self, n_dev) -> FrozenDeposit:
        """The frozen beads as the contact kernels read them (:class:`~warpfiber.kernels.contact.FrozenDeposit`),
        with the count from the device scalar ``n_dev``; valid until the arrays grow (:attr:`layout_key`)."""
        v = FrozenDeposit()
        v.x, v.w, v.next, v.r, v.body = self.x, self.w, self.next, self.r, self.body
        v.n, v.grid, v.query_radius, v.lx, v.ly = n_dev, self.grid.id, self.query_radius, self.lx, self.ly
        return v

    def spheres_view(self) -> FrozenSpheres:
        """The frozen spheres as the contact kernels read them (:class:`~warpfiber.kernels.contact.FrozenSpheres`)."""
        v = FrozenSpheres()
        v.x, v.r, v.n, v.grid, v.query = self.sp_x, self.sp_r, self.n_sp_dev, self.sp_grid.id, self.sp_query_dev
        v.grid_min = self.sphere_grid_min
        return v

    #: up to this many spheres the contact kernel loops over all of them instead of querying their grid
    #: (the same spheres are found). Measured on the CPU (2026-12-18, 100 beads against n random spheres in
    #: 300 µm): the grid's 27 cells cost 0.21 µs a bead at any n, the loop 0.02 / 0.11 / 0.22 µs at 4 / 32 /
    #: 64 spheres. Tests set 0 to exercise the grid.
    sphere_grid_min = 48

    @property
    def layout_key(self):
        """Changes whenever an array a captured graph points to is reallocated."""
        return (self.capacity, self.sp_capacity)

    def drop_sphere(self, x: float, y: float, radius: float) -> float:
        """Drop a sphere (radius m) straight down the vertical through (x, y) (m, in the domain),
        freeze it where it first touches the deposit, a frozen sphere or the substrate, and return
        its centre height (m). Exact: the fall is a straight line, no time stepping."""

        wp = self.wp
        c = wp.vec3d(float(x), float(y), 0.0)
        top = wp.full(1, float(radius), dtype=wp.float64, device=self.device)  # resting on the substrate
        if self.n:
            wp.launch(drop_on_capsules, self.n, inputs=[c, float(radius), self.x, self.w, self.next, self.r,
                                                           self.lx, self.ly], outputs=[top], device=self.device)
        if self.n_sp:
            wp.launch(drop_on_spheres, self.n_sp, inputs=[c, float(radius), self.sp_x, self.sp_r, self.lx,
                                                             self.ly], outputs=[top], device=self.device)
        z = float(top.numpy()[0])
        if self.n_sp + 1 > self.sp_capacity:
            self._alloc_spheres(int(math.ceil(1.5 * self.sp_capacity)) + 1)
        k = self.n_sp
        self.sp_x[k:k + 1].assign(np.array([[x, y, z]], np.float64))
        self.sp_r[k:k + 1].assign(np.array([radius], np.float64))
        self.n_sp += 1
        self.n_sp_dev.fill_(self.n_sp)
        q = self.query_radius + float(radius)
        if q > self.sp_query:
            if q >= 0.5 * min(self.lx, self.ly):
                raise ValueError("sphere contact query radius must be under half the domain size")
            self.sp_query = q
            self.sp_query_dev.fill_(q)
        self.sp_grid.build(self.sp_x[: self.n_sp], self.sp_query)
        wp.launch(raster_spheres, 1, inputs=[self.sp_x, self.sp_r, k, self.hcell, self.nx, self.ny],
                  outputs=[self.hmap], device=self.device)
        return z

    def snapshot(self, n: int, n_sp: int) -> dict:
        """The arrays of the first ``n`` beads and ``n_sp`` spheres (a checkpoint's boundary), with the
        height map of exactly those (rastered again if more have frozen since)."""
        grown = (self.n, self.n_sp) != (n, n_sp)
        return {"x": self.x.numpy()[:n], "w": self.w.numpy()[:n], "next": self.next.numpy()[:n],
                "r": self.r.numpy()[:n], "body": self.body.numpy()[:n],
                "hmap": self.height_map_of(n, n_sp) if grown else self.hmap.numpy(),
                "sp_x": self.sp_x.numpy()[:n_sp], "sp_r": self.sp_r.numpy()[:n_sp]}

    def restore(self, n: int, n_bodies: int, n_sp: int, arrays: dict):
        """Hold exactly what :meth:`snapshot` returned (capacities grown as needed): the beads, the
        spheres, the height map, both hash grids and the spheres' query radius."""
        self.reserve(n - self.n)
        for name in ("x", "w", "next", "r", "body"):
            if n:
                getattr(self, name)[:n].assign(arrays[name])
        self.hmap.assign(arrays["hmap"])
        if n_sp > self.sp_capacity:
            self._alloc_spheres(n_sp)
        self.n, self.n_bodies, self.n_sp = n, n_bodies, n_sp
        self.n_sp_dev.fill_(n_sp)
        if n_sp:
            self.sp_x[:n_sp].assign(arrays["sp_x"])
            self.sp_r[:n_sp].assign(arrays["sp_r"])
            # the spheres' contact reach, as drop_sphere left it (a resumed run without it would let
            # fibres pass through the spacers)
            self.sp_query = self.query_radius + float(np.max(arrays["sp_r"]))
            self.sp_query_dev.fill_(self.sp_query)
            self.sp_grid.build(self.sp_x[:n_sp], self.sp_query)
        self.rebuild_grid()

    def reserve(self, extra: int):
        """Make room for ``extra`` more beads (grows by 1.5× at least)."""
        if self.n + extra > self.capacity:
            self._alloc(max(self.n + extra, int(math.ceil(1.5 * self.capacity))))

    def rebuild_grid(self):
        self.version += 1
        if self.n:
            self.grid.build(self.w[: self.n], self.cell)

    def freeze(self, mobile, start: int = 0, count: int | None = None) -> int:
        """Append mobile beads ``start`` … ``start + count − 1`` (whole chains; default all) of
        ``mobile`` (positions and topology, see :meth:`~warpfiber.mat.solver.ChainSolver.mobile`)
        as one body; update the height map and the grid. Returns the new body's id."""

        wp = self.wp
        n = mobile.n - start if count is None else count
        self.reserve(n)
        off = self.n
        body = self.n_bodies
        wp.launch(freeze_chain, n, inputs=[mobile.x, mobile.first, mobile.last, mobile.radius, body, start, off,
                                             self.lx, self.ly],
                  outputs=[self.x, self.w, self.next, self.r, self.body], device=self.device)
        wp.launch(raster_height, n, inputs=[self.x, self.next, self.r, off, self.hcell, self.nx, self.ny],
                  outputs=[self.hmap], device=self.device)
        self.n += n
        self.n_bodies += 1
        self.rebuild_grid()
        return body

    def height_map_of(self, n: int, n_sp: int) -> np.ndarray:
        """The height map (nx, ny) float32, m, of the first ``n`` frozen beads and ``n_sp`` spheres
        alone, rastered afresh: the same values the incremental map had at those counts (the
        raster is a max, so order does not matter)."""

        wp = self.wp
        h = wp.zeros((self.nx, self.ny), dtype=wp.float32, device=self.device)
        if n:
            wp.launch(raster_height, n, inputs=[self.x, self.next, self.r, 0, self.hcell, self.nx, self.ny],
                      outputs=[h], device=self.device)
        if n_sp:
            wp.launch(raster_spheres, n_sp, inputs=[self.sp_x, self.sp_r, 0, self.hcell, self.nx, self.ny],
                      outputs=[h], device=self.device)
        return h.numpy()

    def max_overlap(self) -> float:
        """Largest overlap between non-bonded frozen elements, fraction of the contact distance."""


        wp = self.wp
        out = wp.zeros(1, dtype=wp.float32, device=self.device)
        if self.n >= 2:
            n_dev = wp.full(1, self.n, dtype=wp.int32, device=self.device)
            wp.launch(measure_overlap, self.n, inputs=[self.view(n_dev)], outputs=[out], device=self.device)
        if self.n_sp:
            wp.launch(sphere_overlap, self.n_sp, inputs=[self.sp_x, self.sp_r, self.n_sp, self.x, self.w,
                                                            self.next, self.r, self.n, self.lx, self.ly],
                      outputs=[out], device=self.device)
        return max(0.0, float(out.numpy()[0]))

    def numpy(self) -> dict:
        """Host copies of the frozen arrays (first ``n`` entries)."""
        n = self.n
        return {
            "x": self.x.numpy()[:n], "next": self.next.numpy()[:n], "r": self.r.numpy()[:n],
            "body": self.body.numpy()[:n], "hmap": self.hmap.numpy(),
            "sp_x": self.sp_x.numpy()[: self.n_sp], "sp_r": self.sp_r.numpy()[: self.n_sp],
        }
