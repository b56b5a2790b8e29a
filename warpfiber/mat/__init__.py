"""Fibre mats: bead-spring fibres deposited one after another onto a periodic collector.

``run_mat(scene, device)`` builds the SI config (:mod:`.config`), the frozen :class:`Deposit`,
the incoming fibre's :class:`ChainModel` and :class:`ChainSolver`, then for each fibre: place it
horizontally at a random position and in-plane angle just above the deposit under it, give it the
deposition velocity, integrate until every bead is slower than the rest speed, and freeze it.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..analysis.structure import caliper_thickness, deposit_measures, svf_profile, thickness_from_heightmap
from ..errors import SimulationError
from ..progress import Progress
from ..results import Result
from .config import MatConfig
from .deposit import Deposit
from .shapes import curly_fiber, straight_fiber
from .solver import ChainModel, ChainSolver, SelfContactList

INTEGRATOR = {"symplectic": "symplectic-euler + non-penetration projection",
              "implicit": "linearly-implicit-theta (θ = {theta:g}) + non-penetration projection"}


class MatEngine:
    """Serial fibre-by-fibre deposition (one incoming fibre at a time)."""

    def __init__(self, cfg: MatConfig, device: str):
        self.cfg, self.device = cfg, device
        d = cfg.diameter
        # contact reach from a bead: its own segment, both radii, the frozen segment
        seg = cfg.bead_spacing
        self.query_radius = 1.05 * (seg + d + seg)
        cap = int(cfg.n_fibers * cfg.n_beads * 1.05) + cfg.n_beads
        self.deposit = Deposit(cfg.lx, cfg.ly, cap, self.query_radius, hcell=0.5 * d, device=device)
        self.shape = curly_fiber if cfg.shape == "curly" else straight_fiber
        template = self.shape(cfg, np.random.default_rng(0))
        self.model = ChainModel.from_polylines([template], [cfg.radius], device)
        self_contact = None
        if cfg.shape == "curly":  # only a curl can meet itself (straight fibres are shorter than the domain)
            frame = cfg.check_every * cfg.dt
            margin = 2.0 * (cfg.velocity + cfg.field_accel * frame) * frame + cfg.diameter
            self_contact = SelfContactList(self.model, cfg.lx, cfg.ly, 2 * cfg.bead_spacing + cfg.diameter, margin)
        self.solver = ChainSolver(self.model, self.deposit, cfg.ks, cfg.kd, (0.0, 0.0, -cfg.field_accel),
                                  cfg.dt, cfg.contact_search, cfg.friction, self_contact, cfg.integrator,
                                  cfg.theta)
        self.rng = np.random.default_rng(cfg.seed)
        self.settle_steps = []
        self.max_pen = 0.0
        self.n_unsettled = 0
        self.elapsed_s = 0.0  # engine time of earlier sessions of a resumed run
        self._t0 = time.perf_counter()
        self._boundary = self._boundary_state()

    def _place(self, pts: np.ndarray):
        """Lift ``pts`` so the fibre's lowest point is a small gap above the deposit below it."""
        from ..kernels import deposit as K

        wp = self.solver.wp
        cfg, dep, st = self.cfg, self.deposit, self.solver.state
        v = np.zeros_like(pts)
        v[:, 2] = -cfg.velocity
        st.assign(pts, v)
        floor = wp.zeros(1, dtype=wp.float32, device=self.device)
        wp.launch(K.footprint_height, self.model.n, inputs=[st.x, self.model.radius, dep.hcell, dep.nx, dep.ny,
                                                           dep.hmap], outputs=[floor], device=self.device)
        z0 = float(floor.numpy()[0])
        gap = 0.1 * cfg.diameter
        pts = pts.copy()
        pts[:, 2] = z0 + gap + cfg.radius + (pts[:, 2] - pts[:, 2].min())
        st.assign(pts, v)
        self.solver.set_escape_height(z0 + gap + cfg.radius + max(cfg.lx, cfg.ly))

    def _impact_hint(self) -> str:
        """The similarity groups of an arriving fibre, for an error message: impact number
        v / (d_f √κ_s) (arrival speed over the elastic wave speed across a bead), damping ratio
        κ_d / (2 √κ_s), and pull number a d_f / v² (the field pull over the arrival's kinetic
        scale). The bundled 3 µm PS mat (20 m/s, κ_s 1e17–2e19, κ_d 1e8, 1.1e5 N/kg) has 0.001–0.02,
        0.01–0.16 and 8e-4; a case far outside rebounds (high impact, low damping) or is hardly
        pulled back down (low pull) — thin fibres at the thick fibres' constants are all three."""
        cfg = self.cfg
        imp = cfg.velocity / (cfg.diameter * math.sqrt(cfg.ks))
        zeta = cfg.kd / (2 * math.sqrt(cfg.ks))
        pull = cfg.field_accel * cfg.diameter / cfg.velocity**2
        return (f"; similarity groups of this fibre: impact v/(d_f √κ_s) = {imp:.2g}, damping κ_d/(2√κ_s) = "
                f"{zeta:.2g}, pull a d_f/v² = {pull:.2g} (the bundled 3 µm PS mat: ≤ 0.02, ≥ 0.01, 8e-4). A "
                "rebound means high impact, low damping or low pull: scale fibers.spring_N_m_kg ∝ 1/d_f², "
                "fibers.damping_N_s_m_kg and fibers.field_force_N_kg ∝ 1/d_f to keep them")

    def deposit_one(self):
        """Deposit the next random fibre."""
        self.deposit_fiber(self.shape(self.cfg, self.rng))

    def deposit_fiber(self, pts: np.ndarray):
        """Drop a fibre with centreline ``pts`` ((n_beads, 3), m; z relative to its lowest point,
        0 for a flat fibre) from just above the deposit under it, integrate until it is at rest, and
        freeze it. The centreline is also the fibre's rest shape."""
        cfg = self.cfg
        if cfg.shape == "curly":
            self.model.set_rest_shape([pts])
            self.solver.self_contact.reset()
        self._place(pts)
        max_steps = int(math.ceil(cfg.max_settle_time / cfg.dt))
        rest_steps = int(math.ceil(cfg.rest_window / cfg.dt))
        steps = 0
        still = 0  # steps since the fibre was first seen slower than the rest speed
        while True:
            try:
                speed, pen = self.solver.advance(cfg.check_every)
            except SimulationError as e:
                raise SimulationError(f"{e}{self._impact_hint()}") from None
            steps += cfg.check_every
            self.max_pen = max(self.max_pen, pen)
            still = still + cfg.check_every if speed < cfg.rest_speed else 0
            if still >= rest_steps:
                break
            if steps >= max_steps:
                self.n_unsettled += 1
                break
        self.settle_steps.append(steps)
        self.deposit.freeze(self.solver.mobile())

    def drop_spacer(self):
        """Release one spacer at a uniform random position; it freezes where it first touches."""
        cfg = self.cfg
        x, y = self.rng.uniform((0.0, 0.0), (cfg.lx, cfg.ly))
        self.deposit.drop_sphere(x, y, 0.5 * cfg.spacer_diameter)

    def run(self, progress=False, checkpointer=None):
        """Deposit ``n_fibers`` fibres; spacers are released in between, in proportion to their
        share (before fibre i, round(n_spacers · (i + ½) / n_fibers) have been released, the rest
        after the last fibre). Continues from a restored snapshot; ``checkpointer.tick(self)`` is
        called at every fibre boundary."""
        cfg = self.cfg
        n_f, n_s = cfg.n_fibers, cfg.n_spacers
        with Progress(n_f, "fibre", enabled=progress, desc="depositing", initial=self.deposit.n_bodies) as bar:
            for i in range(self.deposit.n_bodies, n_f):
                self._boundary = self._boundary_state()
                if checkpointer is not None:
                    checkpointer.tick(self)
                while self.deposit.n_sp < round(n_s * (i + 0.5) / n_f):
                    self.drop_spacer()
                self.deposit_one()
                bar.update(1)
            while self.deposit.n_sp < n_s:
                self.drop_spacer()
        self._boundary = self._boundary_state()

    # -- checkpoints (warpfiber.checkpoint) ---------------------------------------------------
    def _boundary_state(self):
        from ..checkpoint import rng_state

        return {"rng": rng_state(self.rng), "steps": self.solver.steps, "settle_steps": list(self.settle_steps),
                "max_pen": self.max_pen, "n_unsettled": self.n_unsettled}

    def snapshot(self):
        """(meta, arrays) of the last fibre boundary: the frozen deposit, the random generator's
        state before the next fibre was drawn, and the counters."""
        dep = self.deposit
        n, m = dep.n, dep.n_sp
        arrays = {"x": dep.x.numpy()[:n], "w": dep.w.numpy()[:n], "next": dep.next.numpy()[:n],
                  "r": dep.r.numpy()[:n], "body": dep.body.numpy()[:n], "hmap": dep.hmap.numpy(),
                  "sp_x": dep.sp_x.numpy()[:m], "sp_r": dep.sp_r.numpy()[:m]}
        meta = {**self._boundary, "n": n, "n_bodies": dep.n_bodies, "n_sp": m,
                "elapsed_s": self.elapsed_s + time.perf_counter() - self._t0}
        return meta, arrays

    def restore(self, meta, arrays):
        from ..checkpoint import set_rng_state

        wp, dep = self.solver.wp, self.deposit
        n, m = meta["n"], meta["n_sp"]
        dep.reserve(n)
        for name in ("x", "w", "next", "r", "body"):
            if n:
                getattr(dep, name)[:n].assign(arrays[name])
        dep.hmap.assign(arrays["hmap"])
        if m > dep.sp_capacity:
            dep._alloc_spheres(m)
        if m:
            dep.sp_x[:m].assign(arrays["sp_x"])
            dep.sp_r[:m].assign(arrays["sp_r"])
        dep.n, dep.n_bodies, dep.n_sp = n, meta["n_bodies"], m
        dep.n_sp_dev.fill_(m)
        dep.rebuild_grid()
        set_rng_state(self.rng, meta["rng"])
        self.solver.steps = meta["steps"]
        self.settle_steps = list(meta["settle_steps"])
        self.max_pen, self.n_unsettled = meta["max_pen"], meta["n_unsettled"]
        self.elapsed_s = meta["elapsed_s"]
        wp.synchronize_device(self.device)


def run_mat(scene, device: str, progress: bool = False, checkpointer=None, restore=None) -> Result:
    """Deposit a fibre mat for ``scene`` on ``device``; returns the :class:`Result`. ``restore``:
    (meta, arrays) of a checkpoint to continue from; ``checkpointer``: see warpfiber.checkpoint."""
    cfg = MatConfig.from_scene(scene)
    from ..checkpoint import run_engine

    eng = MatEngine(cfg, device)
    run_engine(eng, progress, checkpointer, restore)
    return _mat_result(scene, cfg, eng, eng.elapsed_s + time.perf_counter() - eng._t0)


def _mat_result(scene, cfg: MatConfig, eng: MatEngine, wall: float) -> Result:
    dep = eng.deposit
    h = dep.numpy()
    x, nxt, r, body = h["x"], h["next"], h["r"], h["body"]
    sp_x, sp_r = h["sp_x"], h["sp_r"]
    seg = nxt >= 0
    p0, p1 = x[seg], x[nxt[seg]]
    n_f, n_s = dep.n_bodies, dep.n_sp
    offsets = np.arange(n_f + 1, dtype=np.int64) * cfg.n_beads
    seg_len = np.linalg.norm(p1 - p0, axis=1)
    lengths = seg_len.reshape(n_f, cfg.n_segments).sum(axis=1)  # every fibre has n_segments segments
    fiber_mass = n_f * cfg.fiber_mass
    spacer_mass = n_s * cfg.spacer_mass
    v_fib = fiber_mass / cfg.density
    v_sp = spacer_mass / cfg.spacer_density if n_s else 0.0
    thickness = thickness_from_heightmap(h["hmap"])
    meas = deposit_measures(v_fib + v_sp, cfg.area, thickness, fiber_mass + spacer_mass)
    z, prof = svf_profile(p0, p1, r[seg], cfg.area, dz=0.25 * cfg.diameter, spheres=(sp_x[:, 2], sp_r))
    summary = {
        "steps": eng.solver.steps,
        "thickness_um": thickness * 1e6,
        "svf": meas["svf"],
        "porosity": meas["porosity"],
        "dimensionless_thickness": meas["dimensionless_thickness"],
        "basis_weight_gsm": meas["basis_weight_gsm"],
        "target_basis_weight_gsm": (cfg.basis_weight + cfg.spacer_basis_weight) * 1e3,
        "fiber_basis_weight_gsm": fiber_mass / cfg.area * 1e3,
        "spacer_basis_weight_gsm": spacer_mass / cfg.area * 1e3,
        "n_fibers": n_f,
        "n_spacers": n_s,
        "n_particles": 0,
        "n_beads": int(dep.n) + n_s,
        "max_overlap_frac": dep.max_overlap(),
        "svf_fibers": v_fib / (cfg.area * thickness) if thickness > 0 else float("nan"),
        "thickness_max_um": float(h["hmap"].max()) * 1e6,
        "thickness_caliper_um": caliper_thickness(h["hmap"], dep.hcell, 10 * cfg.diameter) * 1e6,
        "fiber_diameter_um": cfg.diameter * 1e6,
        "fiber_length_um": cfg.fiber_length * 1e6,
        "fiber_length_measured_um": float(np.mean(lengths)) * 1e6 if n_f else 0.0,
        "spacer_diameter_um": cfg.spacer_diameter * 1e6,
        "spring_N_m_kg": cfg.ks,
        "damping_N_s_m_kg": cfg.kd,
        "dt_s": cfg.dt,
        "dt_auto": cfg.dt_auto,
        "integrator": INTEGRATOR[cfg.integrator].format(theta=cfg.theta),
        "contact_search": cfg.contact_search,
        "max_step_penetration_frac": eng.max_pen,
        "settle_steps_mean": float(np.mean(eng.settle_steps)) if eng.settle_steps else 0.0,
        "n_unsettled": eng.n_unsettled,
        "engine_s": wall,
    }
    # spacers are stored as one-bead bodies after the fibres (bodies/kind says which is which)
    arrays = {
        "beads/position_m": np.concatenate([x, sp_x]) if n_s else x,
        "beads/radius_m": np.concatenate([r, sp_r]) if n_s else r,
        "beads/body": np.concatenate([body, n_f + np.arange(n_s, dtype=body.dtype)]) if n_s else body,
        "bodies/kind": np.array([b"fiber"] * n_f + [b"spacer"] * n_s, dtype="S8"),
        "fibers/offsets": offsets,
        "fibers/length_m": lengths,
        "profile/z_um": z * 1e6,
        "profile/svf": prof,
        "surface/height_m": h["hmap"].astype(np.float64),
        "domain/size_m": np.array([cfg.lx, cfg.ly]),
    }
    units = {"beads/body": "body index", "surface/height_m": f"m, cells of {dep.hcell:.6g} m"}
    return Result(summary, scene, arrays, units)
