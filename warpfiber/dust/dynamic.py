"""Dust mode ``dynamic``: the time-stepped reference (dissertation ch. 5.2–5.3), many bodies in flight.

Every sphere of every falling body is integrated with RK4 (the dissertation's scheme): Kelvin–Voigt
bonds between all sphere pairs of a body (rest length = their distance in the body), the body
force, the deposition velocity at release. After each step a sphere closer than d_p to a frozen
sphere is moved apart along the line of centres to exactly d_p (or lifted onto the substrate), and
its body stops and freezes (``kernels/dust.py``: ``rk4_stage``, ``rk4_combine``,
``dynamic_contacts``).

Concurrency: up to ``solver.bodies_in_flight`` bodies fall at once, released in order just above
the deposit under them. A body whose footprint (bounding circle, all orientations) overlaps a
flying body's waits, and so does every later body: bodies in flight together never share a column,
so they cannot touch, and bodies that could meet land in release order. Hence the deposit is the
one of strict one-at-a-time release (up to the O(v dt) contact discretization); the benchmark
``tools/dust_modes.py`` measures it against ``bodies_in_flight = 1``. (Releasing a body above an
overlapping flying one instead is equally exact, but the stacked bodies fall far: on one CPU core
it cost 16× the sphere-steps of one at a time.)

Time step: the smaller of the RK4 stability bound of the stiffest bond mode (a body of k spheres
bonded pairwise has Laplacian eigenvalues up to k: |λ| ≤ kκ_d/2 + √((kκ_d/2)² + kκ_s), dt ≤
``dt_safety`` · 2.5 / |λ|) and the contact resolution (a flying sphere moves at most 0.5 % of d_p
per step), re-evaluated every frame from the fastest body.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..checkpoint import rng_state, set_rng_state
from ..device import init_warp, load_kernels
from ..errors import SimulationError
from ..progress import Progress
from .ballistic import BallisticDust
from .bodies import random_rotations
from ..kernels.dust import dynamic_contacts, rk4_combine, rk4_stage, stop_landed
from ..kernels.errors import DeviceError, decode

STEP_FRAC = 0.005  # largest travel per step, fraction of d_p (the overlap a contact can start with)
MAX_STEPS = 1e9  # a run needing more is refused with the reason (the bond constants)
PEN_TOL = 0.1  # an overlap beyond this fraction of d_p in one step is an error (step too long)


class DynamicDust:
    """Time-stepped deposition (see module docstring). Frozen storage and measures are those of
    :class:`~warpfiber.dust.BallisticDust` (``ballistic``), which it holds as ``self.frozen``."""

    REBUILD = 0  # frozen spheres left to the per-step loop: rebuild the 3-D grid every frame that froze any

    def __init__(self, cfg, device: str, search: str = "grid", in_flight: int = 256, check_every: int = 200,
                 dt_safety: float = 0.5, dt_fixed: float = 0.0):

        wp = init_warp()
        self.wp, self.cfg, self.device = wp, cfg, device
        self.frozen = BallisticDust(cfg, device, search)  # frozen spheres, overlap and height measures
        self.k = k = self.frozen.k
        self.slots = int(min(in_flight, cfg.n_bodies))
        self.check_every = int(check_every)
        n = self.slots * k
        z = lambda: wp.zeros(n, dtype=wp.vec3d, device=device)  # noqa: E731
        self.x, self.v, self.off = z(), z(), z()
        self.kx = [z() for _ in range(4)]
        self.kv = [z() for _ in range(4)]
        self.state = wp.zeros(self.slots, dtype=wp.int32, device=device)
        self.err = wp.zeros(1, dtype=wp.int32, device=device)
        self.speed = wp.zeros(1, dtype=wp.float32, device=device)
        self.dt = wp.zeros(1, dtype=wp.float64, device=device)
        self.n_grid = wp.zeros(1, dtype=wp.int32, device=device)
        self.n_all = wp.zeros(1, dtype=wp.int32, device=device)
        self.grid = wp.HashGrid(128, 128, 64, device=device, dtype=wp.float64)
        self.grid_n = 0
        self.use_grid = 1 if search == "grid" else 0
        self.g = wp.vec3d(0.0, 0.0, -float(cfg.body_force))
        self.ks, self.kd = float(cfg.spring), float(cfg.damping)
        lam = (k * self.kd / 2 + math.sqrt((k * self.kd / 2) ** 2 + k * self.ks)) if k > 1 else 0.0
        self.dt_stable = dt_safety * 2.5 / lam if lam > 0 else math.inf
        self.dt_fixed = float(dt_fixed)  # > 0: the user's step (solver.dt_s), not checked against stability
        self.rng = np.random.default_rng(cfg.seed)
        tmpl = cfg.template
        self.radius = float(np.linalg.norm(tmpl, axis=1).max()) + 0.5 * cfg.diameter  # footprint / bounding
        # host mirrors of the flying slots
        self.slot_body = np.full(self.slots, -1)
        self.slot_xy = np.zeros((self.slots, 2))
        self.released = 0
        self._next = None  # the next body's (xy, rotation), drawn once: a body that waits keeps its draw
        self.steps = 0
        self.dt_min = math.inf
        self.dt_max = 0.0
        self.v_est = float(cfg.velocity)
        # top-surface height map of the frozen deposit (host), cells of d/2, for release heights
        self.hcell = 0.5 * cfg.diameter
        self.hnx = max(1, round(cfg.lx / self.hcell))
        self.hny = max(1, round(cfg.ly / self.hcell))
        self.hmap = np.zeros((self.hnx, self.hny))
        self._graph = None
        self.elapsed_s = 0.0
        self._t0 = time.perf_counter()

    # -- physics terms of one step, in order ---------------------------------------------------
    def _integrate_term(self):
        wp, n = self.wp, self.slots * self.k
        prev = (self.kx[3], self.kv[3])
        for s, c in enumerate((0.0, 0.5, 0.5, 1.0)):
            wp.launch(rk4_stage, n, inputs=[self.x, self.v, prev[0], prev[1], c, self.dt, self.off, self.state,
                                               self.k, self.ks, self.kd, self.g],
                      outputs=[self.kx[s], self.kv[s]], device=self.device)
            prev = (self.kx[s], self.kv[s])
        wp.launch(rk4_combine, n, inputs=[self.x, self.v, self.dt, self.state, self.k,
                                             self.kx[0], self.kv[0], self.kx[1], self.kv[1], self.kx[2], self.kv[2],
                                             self.kx[3], self.kv[3]], outputs=[self.err], device=self.device)

    def _contact_term(self):
        cfg, fr = self.cfg, self.frozen
        self.wp.launch(dynamic_contacts, self.slots * self.k,
                       inputs=[self.x, self.v, self.state, self.k, cfg.diameter, fr.x, self.grid.id, self.use_grid,
                               self.n_grid, self.n_all, cfg.lx, cfg.ly, PEN_TOL],
                       outputs=[self.err], device=self.device)
        self.wp.launch(stop_landed, self.slots * self.k, inputs=[self.v, self.state, self.k],
                       outputs=[self.speed], device=self.device)

    def step(self):
        self._integrate_term()
        self._contact_term()

    def advance(self):
        wp = self.wp
        if self._graph is None:
            load_kernels(self.device, rk4_stage)  # compile outside the capture
            with wp.ScopedCapture(device=self.device, force_module_load=False) as cap:
                for _ in range(self.check_every):
                    self.step()
            self._graph = cap.graph
        wp.capture_launch(self._graph)
        self.steps += self.check_every

    # -- frames -------------------------------------------------------------------------------
    def _local_top(self, xy) -> float:
        """Highest frozen point (m) within the footprint radius of (x, y) (periodic)."""
        r = self.radius
        ci = np.arange(math.floor((xy[0] - r) / self.hcell), math.ceil((xy[0] + r) / self.hcell) + 1)
        cj = np.arange(math.floor((xy[1] - r) / self.hcell), math.ceil((xy[1] + r) / self.hcell) + 1)
        return float(self.hmap.take(ci, axis=0, mode="wrap").take(cj, axis=1, mode="wrap").max())

    def _release(self, state: np.ndarray):
        """Fill empty slots with the next bodies in release order. A body whose footprint overlaps a
        flying body's waits (and every body after it, so the order of bodies that could meet is
        the one-at-a-time order): bodies in flight together never share a column."""
        cfg = self.cfg
        lx, ly = cfg.lx, cfg.ly
        x = v = off = None
        flying = state == 1
        for s in np.flatnonzero(state == 0):
            if self.released >= cfg.n_bodies:
                break
            if self._next is None:
                self._next = (self.rng.uniform((0.0, 0.0), (lx, ly)), random_rotations(self.rng, 1)[0])
            xy, rot = self._next
            if flying.any():
                d = self.slot_xy[flying] - xy
                d -= np.round(d / (lx, ly)) * (lx, ly)
                if (np.hypot(d[:, 0], d[:, 1]) < 2 * self.radius).any():
                    break
            if x is None:
                x, v, off = self.x.numpy(), self.v.numpy(), self.off.numpy()
            self._next = None
            o = cfg.template @ rot.T
            z = self._local_top(xy) + self.radius + 0.5 * cfg.diameter  # clear of the deposit under it
            sl = slice(s * self.k, (s + 1) * self.k)
            x[sl] = np.c_[np.full(self.k, xy[0]), np.full(self.k, xy[1]), np.full(self.k, z)] + o
            v[sl] = (0.0, 0.0, -cfg.velocity)
            off[sl] = o
            state[s] = 1
            flying[s] = True
            self.slot_xy[s] = xy
            self.slot_body[s] = self.released
            self.released += 1
        if x is not None:
            self.x.assign(x)
            self.v.assign(v)
            self.off.assign(off)
            self.state.assign(state)

    def _freeze_landed(self, state: np.ndarray):
        """Move landed bodies into the frozen deposit (in slot order) and the height map."""
        landed = np.flatnonzero(state == 2)
        if not len(landed):
            return state
        wp, cfg, fr, k = self.wp, self.cfg, self.frozen, self.k
        x = self.x.numpy()
        idx = (landed[:, None] * k + np.arange(k)).ravel()
        p = x[idx].copy()
        p[:, 0] %= cfg.lx
        p[:, 1] %= cfg.ly
        n0, m, dev = fr.n, len(p), self.device
        wp.copy(fr.x, wp.array(p, dtype=wp.vec3d, device=dev), dest_offset=n0, count=m)
        wp.copy(fr.col, wp.array(np.c_[p[:, :2], np.zeros(m)], dtype=wp.vec3d, device=dev), dest_offset=n0, count=m)
        wp.copy(fr.body, wp.array(np.repeat(self.slot_body[landed], k).astype(np.int32), dtype=wp.int32, device=dev),
                dest_offset=n0, count=m)
        fr.n += m
        fr.n_bodies += len(landed)
        self._raster(p)
        state[landed] = 0
        self.slot_body[landed] = -1
        self.state.assign(state)
        if fr.n - self.grid_n > self.REBUILD and self.use_grid:  # every step loops over the spheres since
            self.grid.build(fr.x[: fr.n], cfg.diameter)
            self.grid_n = fr.n
        self.n_grid.fill_(self.grid_n)
        self.n_all.fill_(fr.n)
        return state

    def _raster(self, p):
        """Raise the host height map to the tops of spheres ``p`` (N, 3) (m)."""
        r, c = 0.5 * self.cfg.diameter, self.hcell
        span = int(math.ceil(r / c))
        di, dj = np.meshgrid(np.arange(-span, span + 1), np.arange(-span, span + 1), indexing="ij")
        for q in p:
            i0, j0 = int(q[0] // c), int(q[1] // c)
            cx = (i0 + di + 0.5) * c - q[0]
            cy = (j0 + dj + 0.5) * c - q[1]
            h2 = r * r - cx * cx - cy * cy
            m = h2 >= 0
            ii = (i0 + di[m]) % self.hnx
            jj = (j0 + dj[m]) % self.hny
            np.maximum.at(self.hmap, (ii, jj), q[2] + np.sqrt(h2[m]))

    def run(self, progress=False, checkpointer=None):
        """Frames until every body is frozen; ``checkpointer.tick(self)`` at each frame boundary."""
        cfg = self.cfg
        state = self.state.numpy()
        with Progress(cfg.n_bodies, "body", enabled=progress, desc="depositing (dynamic)",
                      initial=self.frozen.n_bodies) as bar:
            while self.frozen.n_bodies < cfg.n_bodies:
                if checkpointer is not None:
                    self._boundary = self._boundary_state()
                    checkpointer.tick(self)
                dt = self.dt_fixed or min(self.dt_stable, STEP_FRAC * cfg.diameter / max(self.v_est, 1e-30))
                self.dt.fill_(dt)
                self.dt_min, self.dt_max = min(self.dt_min, dt), max(self.dt_max, dt)
                self._release(state)
                self.speed.zero_()
                before = self.frozen.n_bodies
                self.advance()
                err = int(self.err.numpy()[0])
                if err:
                    self._raise(err, dt)
                # the fastest body sets the next frame's step (body force accelerates them)
                v = float(self.speed.numpy()[0])
                a = abs(cfg.body_force) * self.check_every * dt
                self.v_est = max(cfg.velocity, v + a)
                state = self._freeze_landed(self.state.numpy())
                bar.update(self.frozen.n_bodies - before)
                if self.steps > MAX_STEPS:
                    raise SimulationError(f"dynamic dust: over {MAX_STEPS:.0e} steps without finishing; the step "
                                          f"({dt:.3g} s) is far too small for these bond constants "
                                          "(dust.spring_N_m_kg, dust.damping_N_s_m_kg)")

    # -- checkpoints (warpfiber.checkpoint), at frame boundaries --------------------------------
    _SCALARS = ("released", "steps", "dt_min", "dt_max", "v_est", "grid_n")

    def _boundary_state(self):
        """Host copies of everything a frame changes (the frozen spheres only grow: their count)."""

        nxt = None if self._next is None else [self._next[0].tolist(), self._next[1].tolist()]
        meta = {"rng": rng_state(self.rng), "next": nxt, "n": self.frozen.n, "n_bodies": self.frozen.n_bodies,
                **{k: getattr(self, k) for k in self._SCALARS},
                "elapsed_s": self.elapsed_s + time.perf_counter() - self._t0}
        arrays = {"fly_x": self.x.numpy().copy(), "fly_v": self.v.numpy().copy(), "fly_off": self.off.numpy().copy(),
                  "fly_state": self.state.numpy().copy(), "slot_body": self.slot_body.copy(),
                  "slot_xy": self.slot_xy.copy(), "hmap": self.hmap.copy()}
        return meta, arrays

    def snapshot(self):
        meta, arrays = self._boundary
        n, fr = meta["n"], self.frozen
        frozen = {"x": fr.x.numpy()[:n], "col": fr.col.numpy()[:n], "body": fr.body.numpy()[:n]}
        return {**meta, "elapsed_s": meta["elapsed_s"]}, {**arrays, **frozen}

    def restore(self, meta, arrays):

        fr, n = self.frozen, meta["n"]
        if n:
            fr.x[:n].assign(arrays["x"])
            fr.col[:n].assign(arrays["col"])
            fr.body[:n].assign(arrays["body"])
        fr.n, fr.n_bodies = n, meta["n_bodies"]
        self.x.assign(arrays["fly_x"])
        self.v.assign(arrays["fly_v"])
        self.off.assign(arrays["fly_off"])
        self.state.assign(arrays["fly_state"])
        self.slot_body, self.slot_xy, self.hmap = arrays["slot_body"], arrays["slot_xy"], arrays["hmap"]
        for k in self._SCALARS:
            setattr(self, k, meta[k])
        self._next = None if meta["next"] is None else (np.array(meta["next"][0]), np.array(meta["next"][1]))
        set_rng_state(self.rng, meta["rng"])
        if self.grid_n and self.use_grid:
            self.grid.build(fr.x[: self.grid_n], self.cfg.diameter)
        self.n_grid.fill_(self.grid_n)
        self.n_all.fill_(n)
        self.elapsed_s = meta["elapsed_s"]

    def _raise(self, err, dt):
        why = decode(err, {
            DeviceError.NAN: "a sphere position or velocity became NaN: the step is unstable for these bond constants",
            DeviceError.PENETRATION: f"a sphere overlapped a frozen one by more than {PEN_TOL:g} d_p in one step"})
        raise SimulationError("dynamic dust: " + "; ".join(why) + f" (dt = {dt:.3g} s, step {self.steps})")
