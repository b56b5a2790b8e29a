"""Dust cakes: rigid bodies of equal spheres falling onto a periodic collector (dissertation ch. 5).

``run_dust(scene, device)``: bodies (:mod:`.bodies`) at uniform random in-plane positions and
uniformly random orientations, released one after another above the deposit, frozen at first
contact with the substrate or the deposit, until the target basis weight.

Mode ``ballistic`` (implemented): the body force and deposition velocity are vertical and equal for
every sphere, so a body translates rigidly straight down until it first touches something; that
contact is found exactly (:mod:`warpfiber.kernels.dust`), with no time stepping, so the deposition
velocity and body force do not change the result. Mode ``dynamic`` (:mod:`.dynamic`) is the
dissertation's time-stepped mass–spring–damper reference, many bodies in flight at once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..analysis.structure import (caliper_thickness, deposit_measures, height_map_cells, svf_profile,
                                  thickness_from_heightmap)
from ..checkpoint import rng_state, set_rng_state
from ..device import init_warp
from ..errors import BadInputError
from ..progress import Progress
from ..results import Result
from .bodies import build_body, random_rotations, union_volume
from ..kernels.dust import body_rest_height, place_body, sphere_pair_overlap
from ..kernels.heightmap import raster_spheres


@dataclass(frozen=True)
class DustConfig:
    """A dust scene in SI: lengths m, density kg/m³, basis weight kg/m²."""

    lx: float
    ly: float
    diameter: float
    density: float
    basis_weight: float
    shape: str
    aspect_ratio: float
    legs: int
    velocity: float
    body_force: float
    mode: str
    seed: int
    spring: float = 1e14  # dynamic mode: κ_s of the bonds (s⁻²)
    damping: float = 1e6  # dynamic mode: κ_d of the bonds (s⁻¹)

    @property
    def template(self) -> np.ndarray:
        """(k, 3) m: sphere offsets of one body from its centroid, axis along z."""
        return build_body(self.shape, self.aspect_ratio, self.legs) * self.diameter

    @property
    def body_volume(self) -> float:
        return union_volume(self.template, self.diameter)

    @property
    def n_bodies(self) -> int:
        return max(1, round(self.basis_weight * self.lx * self.ly / (self.density * self.body_volume)))

    @classmethod
    def from_scene(cls, scene) -> "DustConfig":
        t = scene["dust"]
        lx, ly = (v * 1e-6 for v in scene["domain"]["size_um"])
        d = t["mass_diameter_um"] * 1e-6
        cfg = cls(lx=lx, ly=ly, diameter=d, density=t["density_kg_m3"], basis_weight=t["basis_weight_gsm"] * 1e-3,
                  shape=t["shape"], aspect_ratio=t["aspect_ratio"], legs=t["legs"], velocity=t["velocity_m_s"],
                  body_force=t["body_force_N_kg"], mode=t["mode"], seed=scene.seed,
                  spring=t["spring_N_m_kg"], damping=t["damping_N_s_m_kg"])
        extent = np.ptp(cfg.template, axis=0).max() + d
        if extent >= 0.5 * min(lx, ly):
            raise BadInputError(f"a body ({extent * 1e6:.3g} µm across) must be under half the domain "
                                f"({0.5e6 * min(lx, ly):g} µm)", file=scene.source, key="domain.size_um")
        return cfg


class BallisticDust:
    """Deposits rigid bodies one after another by exact first contact (see module docstring)."""

    REBUILD = 4096  # spheres frozen since the last column-grid build that are checked in a loop

    def __init__(self, cfg: DustConfig, device: str, search: str = "grid"):
        wp = init_warp()
        self.wp, self.cfg, self.device = wp, cfg, device
        self.k = len(cfg.template)
        cap = cfg.n_bodies * self.k
        self.x = wp.zeros(cap, dtype=wp.vec3d, device=device)
        self.col = wp.zeros(cap, dtype=wp.vec3d, device=device)
        self.body = wp.full(cap, -1, dtype=wp.int32, device=device)
        self.grid = wp.HashGrid(128, 128, 1, device=device, dtype=wp.float64)
        self.use_grid = 1 if search == "grid" else 0
        self.n = 0
        self.n_grid = 0
        self.n_bodies = 0
        self.rng = np.random.default_rng(cfg.seed)
        self.offs = wp.zeros(self.k, dtype=wp.vec3d, device=device)
        self.top = wp.zeros(1, dtype=wp.float64, device=device)
        self.elapsed_s = 0.0  # engine time of earlier sessions of a resumed run
        self._t0 = time.perf_counter()

    def drop(self, xy, rot) -> float:
        """Drop one body with rotation ``rot`` (3×3) and centre (x, y) = ``xy`` (m); returns the
        centre height (m) where it froze."""

        wp, cfg = self.wp, self.cfg
        if self.n - self.n_grid > self.REBUILD and self.use_grid:
            self.grid.build(self.col[: self.n], cfg.diameter)
            self.n_grid = self.n
        self.offs.assign(cfg.template @ np.asarray(rot).T)
        c = wp.vec3d(float(xy[0]), float(xy[1]), 0.0)
        self.top.fill_(-1e30)
        wp.launch(body_rest_height, self.k, inputs=[c, self.offs, cfg.diameter, self.x, self.col, self.grid.id,
                                                       self.use_grid, self.n_grid, self.n, cfg.lx, cfg.ly],
                  outputs=[self.top], device=self.device)
        zc = float(self.top.numpy()[0])
        wp.launch(place_body, self.k, inputs=[wp.vec3d(float(xy[0]), float(xy[1]), zc), self.offs,
                                                 self.n_bodies, self.n, cfg.lx, cfg.ly],
                  outputs=[self.x, self.col, self.body], device=self.device)
        self.n += self.k
        self.n_bodies += 1
        return zc

    def drop_random(self) -> float:
        cfg = self.cfg
        return self.drop(self.rng.uniform((0.0, 0.0), (cfg.lx, cfg.ly)), random_rotations(self.rng, 1)[0])

    def run(self, progress=False, checkpointer=None):
        """Drop the remaining bodies (all, or those after a restored snapshot); ``checkpointer.tick``
        at every body boundary."""

        with Progress(self.cfg.n_bodies, "body", enabled=progress, desc="depositing", initial=self.n_bodies) as bar:
            while self.n_bodies < self.cfg.n_bodies:
                self._boundary = (rng_state(self.rng), self.n, self.n_bodies)
                if checkpointer is not None:
                    checkpointer.tick(self)
                self.drop_random()
                bar.update(1)
        self._boundary = (rng_state(self.rng), self.n, self.n_bodies)

    # -- checkpoints (warpfiber.checkpoint) ---------------------------------------------------
    def snapshot(self):
        """(meta, arrays) at the last body boundary (a drop interrupted half-way is not in it)."""
        rng, n, nb = getattr(self, "_boundary", (None, self.n, self.n_bodies))
        if rng is None:

            rng = rng_state(self.rng)
        meta = {"rng": rng, "n": n, "n_bodies": nb, "n_grid": min(self.n_grid, n),
                "elapsed_s": self.elapsed_s + time.perf_counter() - self._t0}
        return meta, {"x": self.x.numpy()[:n], "col": self.col.numpy()[:n], "body": self.body.numpy()[:n]}

    def restore(self, meta, arrays):

        n = meta["n"]
        if n:
            self.x[:n].assign(arrays["x"])
            self.col[:n].assign(arrays["col"])
            self.body[:n].assign(arrays["body"])
        self.n, self.n_bodies, self.n_grid = n, meta["n_bodies"], meta["n_grid"]
        if self.n_grid:  # the grid exactly as it was: the same spheres in the grid, the rest in the loop
            self.grid.build(self.col[: self.n_grid], self.cfg.diameter)
        set_rng_state(self.rng, meta["rng"])
        self.elapsed_s = meta["elapsed_s"]

    def max_overlap(self) -> float:
        """Largest overlap between spheres of different bodies, fraction of d_p."""

        wp, cfg = self.wp, self.cfg
        if self.n < 2:
            return 0.0
        g = wp.HashGrid(128, 128, 64, device=self.device, dtype=wp.float64)
        g.build(self.x[: self.n], cfg.diameter)
        out = wp.zeros(1, dtype=wp.float32, device=self.device)
        wp.launch(sphere_pair_overlap, self.n, inputs=[self.x, self.body, g.id, cfg.diameter, cfg.lx, cfg.ly],
                  outputs=[out], device=self.device)
        return max(0.0, float(out.numpy()[0]))

    def height_map(self, hcell):
        wp, cfg = self.wp, self.cfg
        nx, ny, cell = height_map_cells(cfg.lx, cfg.ly, hcell)
        hmap = wp.zeros((nx, ny), dtype=wp.float32, device=self.device)
        r = wp.full(max(1, self.n), 0.5 * cfg.diameter, dtype=wp.float64, device=self.device)
        if self.n:
            wp.launch(raster_spheres, self.n, inputs=[self.x, r, 0, cell, nx, ny], outputs=[hmap],
                      device=self.device)
        return hmap.numpy(), cell


def spheres_by_body(result) -> np.ndarray:
    """Sphere centres (m) of a dust result grouped by body id (release order): (n_bodies, k, 3).
    Two runs of one seed release the same bodies in the same order, whatever the mode."""
    o = np.argsort(result["beads/body"], kind="stable")
    return result["beads/position_m"][o].reshape(-1, result.summary["spheres_per_body"], 3)


def bulk_svf(z, prof, thickness):
    """Mean SVF of the slices between 20 % and 80 % of the thickness: away from the substrate's
    wall effect and the rough top."""
    sel = (z >= 0.2 * thickness) & (z <= 0.8 * thickness)
    return float(prof[sel].mean()) if sel.any() else float("nan")


def dust_result(scene, cfg: DustConfig, eng: BallisticDust, wall: float) -> Result:
    n = eng.n
    x = eng.x.numpy()[:n]
    body = eng.body.numpy()[:n]
    r = np.full(n, 0.5 * cfg.diameter)
    hmap, cell = eng.height_map(0.5 * cfg.diameter)
    thickness = thickness_from_heightmap(hmap)
    vol = eng.n_bodies * cfg.body_volume
    mass = vol * cfg.density
    area = cfg.lx * cfg.ly
    meas = deposit_measures(vol, area, thickness, mass)
    # exact sphere slices; bricks' internal lens overlaps are removed in proportion (≤ 2.3 % of a body)
    z, prof = svf_profile(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), area, dz=0.25 * cfg.diameter,
                          spheres=(x[:, 2], r))
    prof *= cfg.body_volume / (eng.k * math.pi / 6 * cfg.diameter ** 3)
    summary = {
        "steps": 0,
        "mode": cfg.mode,
        "thickness_um": thickness * 1e6,
        "svf": meas["svf"],
        "porosity": meas["porosity"],
        "dimensionless_thickness": meas["dimensionless_thickness"],
        "basis_weight_gsm": meas["basis_weight_gsm"],
        "target_basis_weight_gsm": cfg.basis_weight * 1e3,
        "n_fibers": 0,
        "n_spacers": 0,
        "n_particles": eng.n_bodies,
        "n_beads": n,
        "max_overlap_frac": eng.max_overlap(),
        "svf_bulk": bulk_svf(z, prof, thickness),
        "thickness_max_um": float(hmap.max()) * 1e6,
        "thickness_caliper_um": caliper_thickness(hmap, cell, 10 * cfg.diameter) * 1e6,
        "shape": cfg.shape,
        "aspect_ratio": cfg.aspect_ratio,
        "legs": cfg.legs,
        "spheres_per_body": eng.k,
        "body_volume_um3": cfg.body_volume * 1e18,
        "mass_diameter_um": cfg.diameter * 1e6,
        "engine_s": wall,
    }
    arrays = {
        "beads/position_m": x, "beads/radius_m": r, "beads/body": body,
        "bodies/kind": np.array([cfg.shape.encode()[:16]] * eng.n_bodies, dtype="S16"),
        "profile/z_um": z * 1e6, "profile/svf": prof,
        "surface/height_m": hmap.astype(np.float64), "domain/size_m": np.array([cfg.lx, cfg.ly]),
    }
    units = {"beads/body": "body index", "surface/height_m": f"m, cells of {cell:.6g} m"}
    return Result(summary, scene, arrays, units)
