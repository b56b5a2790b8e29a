"""The jet solver: a batch of independent jets integrated together, frame by frame.

On the device, a frame is ``n`` steps replayed as one captured graph; each step is the ordered
list of physics terms — (0) with jet.viscous_bending, the bending dissipation taken implicitly on
the velocities (a block-pentadiagonal solve per jet), (1) the derivatives of (x, v, σ) (Maxwell tension, surface tension, field,
Coulomb, gravity, air drag) and the integrator update (RK4, or symplectic Euler with the exact
Maxwell stress), (2) landing on the collector, (3) the clock, (4) solvent evaporation and the
rheology it changes, (5) the beads' lumped masses and charges. Between frames the host inserts new
beads at the nozzle, splits over-stretched segments (refinement), drops beads buried under later
landed ones, records landings and snapshots, and picks each jet's next stable step from its state.
Each jet keeps its own frames (length, step, host terms): a jet in a batch is the jet alone, bit for bit;
the batch runs until the next jet's frame ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..device import init_warp, load_kernels
from ..errors import SimulationError
from .config import STABILITY, JetConfig, bending_travel, segment_lengths, segment_lengths_batch, stable_dt_batch
from ..kernels.errors import DeviceError, decode
from ..kernels.chain_pcr import V6, Blk, pcr_level
from ..kernels.jet import (HELD, JetParams, clock, coulomb_sources, evaporate, ground, hold_for_bending,
                           hold_for_insertion, hold_for_stiffness, land, lump,
                           maxwell_exact, probe, pump, rates,
                           bending_assemble, bending_pack, bending_pcr_finish, bending_solve,
                           rk4_combine, symplectic_update)

HELD_STATE = int(HELD)  # the frozen state of a bead held by the closure (kernels/jet.py)

# per-bead host arrays moved with the beads on insertion, refinement and pruning
BEAD = ("x", "v", "sig", "vol", "vol0", "G", "theta", "frozen", "land_t", "land_v", "land_a", "land_cp")
VEC = {"x", "v", "land_v", "probe_v"}
# per-bead arrays of a batch with a probe plane (jet.probe_height_mm): the first crossing's time, velocity, jet
# radius and polymer fraction (kernels/jet.py probe)
PROBE = ("probe_t", "probe_v", "probe_a", "probe_cp")
# per-bead host-only arrays moved with them: the bead's id, and whether its (dried, over-long) segment has
# been counted in JetLog.dry_unsplit
HOST_ONLY = ("id", "dry_seen")
# ... and with a probe plane, whether the bead's crossing has been logged (JetLog.probe_*)
PROBE_HOST = ("probe_seen",)


#: how much stiffer than at a frame's start a segment may get within the frame (its ω against the frame's step,
#: hold_for_stiffness) before the jet stops and the host picks a shorter step: 1 keeps every step within the
#: dt_safety the step was picked for. Measured on ps-jet at dt_safety 0.5 (docs/jet.md, "The step within a frame"):
#: 2 lets phase 0's flight come out 2.6 % long again, 1.25 saves steps on one member and costs them on the other.
STIFFNESS_SLACK = 1.0


@dataclass
class JetLog:
    """What one jet leaves behind: landings, snapshots and counters (SI)."""

    landed_t: list = field(default_factory=list)
    landed_x: list = field(default_factory=list)
    landed_v: list = field(default_factory=list)
    landed_a: list = field(default_factory=list)
    landed_cp: list = field(default_factory=list)  # polymer weight fraction at landing
    landed_vol0: list = field(default_factory=list)  # m³, the fluid its segment left the nozzle with
    landed_id: list = field(default_factory=list)
    # first crossings of the probe plane (jet.probe_height_mm): time (s), velocity (m/s), jet radius (m),
    # polymer fraction (1), the crossing segment's fluid as it left the nozzle (m³), bead id
    probe_t: list = field(default_factory=list)
    probe_v: list = field(default_factory=list)
    probe_a: list = field(default_factory=list)
    probe_cp: list = field(default_factory=list)
    probe_vol0: list = field(default_factory=list)
    probe_id: list = field(default_factory=list)
    snaps: list = field(default_factory=list)  # (t, x, a, sigma, v)
    first_land: dict | None = None
    inserted: int = 0
    refined: int = 0
    dry_unsplit: int = 0  # segments longer than max_segment left whole because they had dried (refine)
    max_n: int = 0
    steps: int = 0
    pairs: int = 0  # Coulomb pair evaluations (n² per derivative evaluation)
    fed_volume: float = 0.0  # m³ of solution that left the nozzle, the initial column included
    initial_volume: float = 0.0  # m³, the column hanging at t = 0
    n_initial: int = 0  # beads of that column (ids 0 … n_initial − 1)
    done: bool = False
    error: str = ""  # why the jet stopped early (JetBatch(fail_fast=False)); "" = it finished
    t: float = 0.0
    envelope: float = 0.0

    @property
    def fed_rate(self) -> float:
        """m³/s: the fluid the jet took off the nozzle after t = 0, over the time run (0 before any)."""
        return (self.fed_volume - self.initial_volume) / self.t if self.t > 0 else 0.0


class JetBatch:
    """``cfgs``: one :class:`JetConfig` per jet (same integrator); ``device``: Warp device; ``bending_solver``
    (jets with viscous bending): ``"sweep"``, one thread a jet eliminating bead by bead (the CPU's default), or
    ``"pcr"``, parallel cyclic reduction over bead pairs (a GPU's default); the same system, solved to round-off
    (tests/test_jet.py). ``shared``: whether the kernels work on the host's own arrays (None: on the CPU);
    False on the CPU takes a GPU's path of copies between frames (the test of that path)."""

    def __init__(self, cfgs: list[JetConfig], device: str, capacity: int = 64, fail_fast: bool = True,
                 bending_solver: str | None = None, shared: bool | None = None):
        wp = init_warp()

        self.wp, self.device = wp, device
        self.cfgs = list(cfgs)
        self.fail_fast = fail_fast  # False: a failing jet stops with JetLog.error, the others go on
        self.J = len(cfgs)
        if len({c.integrator for c in cfgs}) != 1:
            raise ValueError("all jets of a batch must use the same integrator")
        self.integrator = cfgs[0].integrator
        self.evaporating = any(c.evaporation for c in cfgs)
        self.pumped = any(c.feed == "pump" for c in cfgs)
        self.bending = any(c.viscous_bending for c in cfgs)
        # the step's bounds that read the velocities (viscous bending's geometry, JETSPIN's closure's events)
        self.dt_reads_v = self.bending or any(c.top_closure == "jetspin" for c in cfgs)
        self.probing = any(c.probe_height > 0 for c in cfgs)
        self.bead_keys = BEAD + (PROBE if self.probing else ())  # the per-bead arrays this batch needs
        self.host_keys = HOST_ONLY + (PROBE_HOST if self.probing else ())
        if bending_solver is None:
            bending_solver = "sweep" if wp.get_device(device).is_cpu else "pcr"
        if bending_solver not in ("sweep", "pcr"):
            raise ValueError(f"bending_solver must be 'sweep' or 'pcr', not {bending_solver!r}")
        self.bending_solver = bending_solver
        self.step_insertion = any(c.insertion and c.insertion_check == "step" for c in cfgs)
        for c in cfgs:
            if c.top_closure == "jetspin" and (c.feed != "drawn" or c.insertion_check != "step"):
                raise ValueError('top_closure "jetspin" needs feed "drawn" and insertion_check "step"')
        self.nozzle = np.array([[0.0, 0.0, c.distance] for c in cfgs])
        # True: every jet's host terms run every frame, and a jet _due did not flag must come out unchanged
        # but for its counters (RuntimeError otherwise): the oracle of the skip (tests/test_jet.py)
        self.audit_due = False
        # False: the bending's geometric bound only at each frame's start (as before 2026-12-24), not every step
        # (hold_for_bending): what the per-step check prevents (tests/test_jet.py)
        self.bending_hold = True
        # False: the stiffness bound only at each frame's start (as before 2026-12-25), not every step
        # (hold_for_stiffness): what the per-step check prevents (tests/test_jet.py)
        self.stiffness_hold = True
        self.auto_step = any(c.dt_fixed <= 0 for c in cfgs)  # (a batch of fixed steps has no stiffness to check)
        # observers of every frame (warpfiber/jet/energy.py EnergyAudit): before_host(batch, jets) after the
        # device steps, after_host(batch, jets) after the host's terms and the upload, for the jets that ended
        # a frame; none in a plain run
        self.observers = []
        params = []
        for c, noz in zip(cfgs, self.nozzle):
            p = JetParams()
            p.nozzle = wp.vec3d(*noz)
            p.field, p.g, p.alpha = c.field, c.gravity, c.surface_tension
            p.rho, p.rho_q = c.density, c.charge_density
            p.evap = 1 if c.evaporation else 0
            p.diff, p.dc, p.nu_air = c.vapor_diffusivity, c.vapor_excess, c.air_nu
            p.cp0, p.cp_solid = c.cp0, c.solid_fraction
            p.mu0, p.theta0, p.vb, p.vm = c.viscosity, c.relaxation_time, c.viscosity_B, c.viscosity_m
            p.rho_air, p.soft_scale = c.air_density, c.coulomb_softening
            p.soft_form = 1 if c.coulomb_softening_form == "linear" else 0
            p.soft_noz = c.nozzle_radius if p.soft_form == 1 else 0.0
            p.feed = c.flow_rate if c.feed == "pump" else 0.0
            p.solid_G = c.solid_modulus
            p.rheo, p.vn = (1, c.viscosity_exponent) if c.rheology == "entangled" else (0, 0.0)
            p.bend = 1 if c.viscous_bending else 0
            p.capillary = 1 if c.capillary == "surface-energy" else 0
            p.bend_travel = bending_travel(c)  # stable_dt's geometric bound, checked every step
            p.slender = 1 if c.slender_coulomb else 0
            p.probe_z = c.probe_height if c.probe_height > 0 else -1.0  # (-1: below the collector, never crossed)
            p.insert_length = c.insert_length if c.insertion and c.insertion_check == "step" else 0.0
            p.closure = 1 if c.top_closure == "jetspin" else 0
            p.q_full = c.charge_density * math.pi * c.nozzle_radius**2 * c.insert_length
            if c.needle_radius > 0:  # the hyperboloidal needle's field (kernels/jet.py: needle_field)
                p.needle = 1
                p.focal = math.sqrt(c.distance * (c.distance + c.needle_radius))
                p.eta0 = c.distance / p.focal
                p.phi_scale = c.voltage / math.atanh(p.eta0)
            params.append(p)
        self.params = wp.array(params, dtype=JetParams, device=device)
        self.logs = [JetLog() for _ in cfgs]
        self.next_id = np.zeros(self.J, np.int64)
        self.n = np.zeros(self.J, np.int64)
        self.t = np.zeros(self.J)
        self.dt = np.zeros(self.J)
        self.dt_prev = np.zeros(self.J)  # s: each jet's step in its last frame (0 before its first)
        self.mean_kick = True  # False: a frame's first kick is its own dt (as before 2026-12-25, for comparison)
        self.w2_lim = np.zeros(self.J)  # s⁻²: the frame's stiffness limit (hold_for_stiffness)
        self.next_snap = np.zeros(self.J)
        # each jet's own frame: steps in it, steps left, its start time and bead count (JetBatch.frame)
        self.frame_steps = np.zeros(self.J, np.int64)
        self.frame_left = np.zeros(self.J, np.int64)
        self.frame_t0 = np.zeros(self.J)
        self.frame_n0 = np.zeros(self.J, np.int64)
        self.at_boundary = np.zeros(self.J, bool)
        # on the CPU the device's per-bead arrays are the host's (wp.array(..., copy=False)); elsewhere a frame's
        # readbacks go through pinned host mirrors, all copies queued and waited for once (_fetch)
        self.shared = wp.get_device(device).is_cpu if shared is None else bool(shared)
        if self.shared and not wp.get_device(device).is_cpu:
            raise ValueError("shared host arrays need the CPU")
        self._pin = {}
        self._alloc(capacity)
        for j, c in enumerate(cfgs):
            self._initial_jet(j)
        self.upload()

    # -- storage ---------------------------------------------------------------------------------
    def _alloc(self, cap: int):
        old = getattr(self, "h", None)
        self.C = cap
        h = {}
        for k in self.bead_keys:
            shape = (self.J, cap, 3) if k in VEC else (self.J, cap)
            dtype = np.int32 if k == "frozen" else np.float64
            h[k] = np.zeros(shape, dtype)
        h["id"] = np.full((self.J, cap), -1, np.int64)
        for k in self.host_keys:
            if k != "id":  # the others are flags
                h[k] = np.zeros((self.J, cap), np.int8)
        if old is not None:
            c0 = old["x"].shape[1]
            for k in h:
                h[k][:, :c0] = old[k]
        self.h = h
        wp = self.wp
        vec = lambda: wp.zeros((self.J, cap), dtype=wp.vec3d, device=self.device)  # noqa: E731
        f64 = lambda: wp.zeros((self.J, cap), dtype=wp.float64, device=self.device)  # noqa: E731
        if self.shared:  # the CPU: the kernels work on the host arrays themselves (no copies between frames)
            d = {k: wp.array(h[k], dtype=wp.vec3d if k in VEC else (wp.int32 if k == "frozen" else wp.float64),
                             copy=False, device=self.device) for k in self.bead_keys}
        else:
            d = {k: (vec() if k in VEC else f64()) for k in self.bead_keys if k != "frozen"}
            d["frozen"] = wp.zeros((self.J, cap), dtype=wp.int32, device=self.device)
        for k in ("m", "q", "soft", "x_old"):
            d[k] = vec() if k == "x_old" else f64()
        for s in range(4):
            d[f"k{s}x"], d[f"k{s}v"], d[f"k{s}s"] = vec(), vec(), f64()
        d["zx"], d["zv"], d["zs"] = vec(), vec(), f64()  # zero stage increments
        # a stage's Coulomb sources (kernels/jet.py coulomb_sources): position and charge; softening radius (², form 0)
        d["src"], d["src_soft"] = wp.zeros((self.J, cap), dtype=wp.vec4d, device=self.device), f64()
        if self.bending:  # the bending solve's block rows (only for scenes that bend)
            for k in ("bend_D", "bend_U1", "bend_U2"):
                d[k] = wp.zeros((self.J, cap), dtype=wp.mat33d, device=self.device)
            d["bend_rhs"] = vec()
            if self.bending_solver == "pcr":  # bead pairs: two buffers of block rows, read and written by turns
                self.cs = (cap + 1) // 2
                g = self.J * self.cs
                for k in ("S", "L", "U"):
                    for t in "ab":
                        d[f"pcr_{k}{t}"] = wp.zeros(g, dtype=Blk, device=self.device)
                for t in "ab":
                    d[f"pcr_b{t}"] = wp.zeros(g, dtype=V6, device=self.device)
                d["pcr_k"] = wp.zeros(g, dtype=wp.int32, device=self.device)
                d["pcr_m"] = wp.zeros(g, dtype=wp.int32, device=self.device)
                self.pcr_levels = max(1, int(math.ceil(math.log2(max(self.cs, 2)))))
        # (w2_lim: J, s⁻², the stiffest mode the frame's step allows, hold_for_stiffness; 0 = unchecked)
        # (dt_kick: J, s, the next symplectic kick's span where > 0, JetBatch._choose_steps)
        # (pump_work: J, the pump's, cumulative)
        for k in ("t", "dt", "dt_kick", "q_noz", "envelope", "pump_work", "w2_lim"):
            d[k] = wp.zeros(self.J, dtype=wp.float64, device=self.device)
        if old is not None:  # (a counter, not state the host holds: carried over to the larger arrays)
            d["pump_work"].assign(self.d["pump_work"].numpy())
            d["dt_kick"].assign(self.d["dt_kick"].numpy())  # (device state mid-frame, like the counter)
        d["n"] = wp.zeros(self.J, dtype=wp.int32, device=self.device)
        d["err"] = wp.zeros(self.J, dtype=wp.int32, device=self.device)
        self.d = d
        self._graphs = {}

    def upload(self, beads: bool = True):
        """The host's state to the device (``beads`` False: the per-bead arrays are unchanged since the
        last download, only the counts, clocks and lumped masses go)."""
        if beads and not self.shared:
            for k in self.bead_keys:
                self.d[k].assign(np.ascontiguousarray(self.h[k]))
        running = np.array([0 if lg.done else n for lg, n in zip(self.logs, self.n)], np.int32)
        self.d["n"].assign(running)
        self.d["t"].assign(self.t)
        self.d["envelope"].assign(np.array([lg.envelope for lg in self.logs]))
        self._launch_lump()

    def _fetch(self, keys) -> dict:
        """Host copies of the device arrays ``keys`` (numpy; on the CPU the arrays themselves): on a GPU each is
        copied into a pinned host mirror on the launch stream and the stream is waited for once, not once an
        array as ``wp.array.numpy()`` does (a frame's 20-odd readbacks each cost a host sync; docs/jet.md "The
        step within a frame"). The returned arrays are overwritten by the next fetch: copy what is kept."""
        wp = self.wp
        if self.shared:
            return {k: self.d[k].numpy() for k in keys}
        cuda = wp.get_device(self.device).is_cuda  # (False: a CPU batch run unshared, as a test does)
        for k in keys:
            src, pin = self.d[k], self._pin.get(k)
            if pin is None or pin.shape != src.shape:
                pin = self._pin[k] = wp.empty(src.shape, dtype=src.dtype, device="cpu", pinned=cuda)
            wp.copy(pin, src)
        if cuda:
            wp.synchronize_stream(self.device)  # (the copies and the frame's graphs share its current stream)
        return {k: self._pin[k].numpy() for k in keys}

    def _download(self):
        """The frame's device state to the host (``h``, ``t``, the envelopes); returns the error words (J,) and
        which jets the device stopped within the frame (n = 0: an insertion due, or a step check), (J,) bool."""
        got = self._fetch(((() if self.shared else self.bead_keys) + ("t", "envelope", "err", "n")))
        if not self.shared:
            for k in self.bead_keys:
                self.h[k][...] = got[k]
        self.t[:] = got["t"]
        for j, lg in enumerate(self.logs):
            lg.envelope = float(got["envelope"][j])
        return got["err"].copy(), got["n"] == 0

    # -- host operations between frames -----------------------------------------------------------
    def _insert(self, j: int, i: int, vals: dict):
        """Insert a bead before index i of jet j (host arrays), moving the rest up."""
        n = int(self.n[j])
        if n + 1 > self.C:
            self._alloc(2 * self.C)
        h = self.h
        for k in self.bead_keys + self.host_keys:
            if i < n:  # (an append at the top moves nothing)
                h[k][j, i + 1:n + 1] = h[k][j, i:n].copy()
            h[k][j, i] = vals.get(k, 0)
        h["id"][j, i] = self.next_id[j]
        self.next_id[j] += 1
        self.n[j] = n + 1
        self.logs[j].max_n = max(self.logs[j].max_n, n + 1)

    def _initial_jet(self, j: int):
        """The jet at t = 0: a straight column of nozzle-radius fluid hanging ``initial_length`` below
        the nozzle (one insertion length if 0), cut into segments of about the insertion length, leaving at
        the feed speed.
        A fixed physical length makes the start the same at every resolution; a single first segment of
        one insertion length would make the initial hanging mass (hence the start) scale with it."""
        c = self.cfgs[j]
        total = max(c.initial_length, c.insert_length)
        k = max(1, int(round(total / c.insert_length)))
        seg = total / k
        vol = math.pi * c.nozzle_radius**2 * seg
        for i in range(k):  # the leading (deepest) bead first; the top one leaves with the nozzle perturbation
            off = self._perturbation(j) if i == k - 1 else np.zeros(3)
            self._feed(j, self.nozzle[j] + off + np.array([0.0, 0.0, -(k - i) * seg]), vol)
        self.logs[j].initial_volume = self.logs[j].fed_volume
        self.logs[j].n_initial = k

    def _feed(self, j: int, pos, vol: float):
        """Append a newest bead at ``pos`` (m) whose segment to the nozzle is ``vol`` (m³) of fresh
        fluid leaving at the feed speed, and count it as fed."""
        c = self.cfgs[j]
        self._insert(j, int(self.n[j]), {"x": pos, "v": np.array([0.0, 0.0, -c.feed_speed]), "vol": vol,
                                         "vol0": vol, "G": c.modulus, "theta": c.relaxation_time})
        lg = self.logs[j]
        lg.inserted += 1
        lg.fed_volume += vol

    def _perturbation(self, j: int):
        """(3,) m: the circular nozzle perturbation's lateral offset of a bead inserted now in jet j."""
        c = self.cfgs[j]
        w = 2 * math.pi * c.perturbation_frequency * self.t[j] + c.perturbation_phase
        A = c.perturbation_amplitude
        return np.array([A * math.cos(w), A * math.sin(w), 0.0])

    def append_at_nozzle(self, j: int, depth: float):
        """A new newest bead at ``depth`` below the nozzle, displaced by the nozzle perturbation; its
        segment to the nozzle is new fluid at the nozzle radius (volume π a₀² l)."""
        c = self.cfgs[j]
        pos = self.nozzle[j] + (self._perturbation(j) + np.array([0.0, 0.0, -depth]))
        l = float(np.linalg.norm(self.nozzle[j] - pos))
        self._feed(j, pos, math.pi * c.nozzle_radius**2 * l)

    def split_at_nozzle(self, j: int, depth: float):
        """Pumped feed: cut the top segment (its fluid is what the pump delivered and the jet drew out)
        with a new newest bead ``depth`` below the nozzle, displaced by the nozzle perturbation. The
        fluid is shared by length (uniform cross-section), both parts keep the stress and rheology, and
        the new bead moves at the velocity interpolated between the old newest bead and the fluid
        leaving the nozzle, so volume and charge are conserved exactly (nothing new enters here)."""
        c, h = self.cfgs[j], self.h
        n = int(self.n[j])
        i = n - 1
        noz = self.nozzle[j]
        xb = h["x"][j, i]
        l = float(np.linalg.norm(noz - xb))
        f = depth / l  # the share of the segment above the new bead
        pos = noz + f * (xb - noz) + self._perturbation(j)
        v_noz = np.array([0.0, 0.0, -c.feed_speed])
        vals = {"x": pos, "v": v_noz + f * (h["v"][j, i] - v_noz), "sig": h["sig"][j, i], "G": h["G"][j, i],
                "theta": h["theta"][j, i], "vol": f * h["vol"][j, i], "vol0": f * h["vol0"][j, i]}
        h["vol"][j, i] *= 1.0 - f
        h["vol0"][j, i] *= 1.0 - f
        self._insert(j, n, vals)
        self.logs[j].inserted += 1

    def _jetspin_top(self, j: int):
        """JETSPIN's top closure (Lauricella et al. 2015), drawn feed: when the newest free bead is 1.5 Δ
        from the nozzle, a bead of fresh fluid (π a₀² Δ) is placed Δ below it on the nozzle line and held
        there (``frozen`` = HELD: no forces, not moved, its charge ramped in by ``lump``); when its leading
        neighbour is 2 Δ away it is released, stress-free, at the mean of that neighbour's velocity and
        the feed's. One of the two per call (the device stopped the jet at the first that came due)."""
        c, h = self.cfgs[j], self.h
        n = int(self.n[j])
        noz = self.nozzle[j]
        v_feed = np.array([0.0, 0.0, -c.feed_speed])
        if h["frozen"][j, n - 1] == HELD_STATE:
            if n > 1 and np.linalg.norm(h["x"][j, n - 2] - noz) >= 2.0 * c.insert_length:
                h["frozen"][j, n - 1] = 0
                h["sig"][j, n - 2] = 0.0  # the segment stretched while its top bead was held
                h["v"][j, n - 1] = 0.5 * (h["v"][j, n - 2] + v_feed)
        elif np.linalg.norm(h["x"][j, n - 1] - noz) > 1.5 * c.insert_length:
            self.append_at_nozzle(j, c.insert_length)
            h = self.h  # the insertion may have grown the arrays
            h["frozen"][j, n] = HELD_STATE
            h["v"][j, n] = v_feed

    def refine(self, j: int):
        """Split every segment longer than max_segment at its midpoint (a spline midpoint lands off
        the chord where neighbouring segments differ much in length, and can then split again);
        each half keeps half the volume (and charge), the stress and the rheology; the new bead moves
        at the mean velocity of the ends, so lumped mass, charge and momentum are conserved.

        A segment that has dried to the solid fraction is left whole: refinement resolves the wet
        jet's path, and splitting a dried loop again and again as it is drawn out halves its beads'
        mass each time — ps-cone-jet at 50 µm insertion made beads of 6e-29 kg (from 1.3e-13) that were
        flung away at 4.8 km/s at 9.65 ms (docs/jet.md, "What threw the 50 µm jet back")."""
        c, h = self.cfgs[j], self.h
        if not math.isfinite(c.max_segment):
            return
        n = int(self.n[j])
        long = np.nonzero(segment_lengths(h["x"][j, :n], self.nozzle[j]) > c.max_segment)[0]
        long = long[(long < n - 1) & (h["frozen"][j, long] == 0)]  # the nozzle segment grows into insertions
        if c.evaporation:  # dried: at the evaporation kernel's floor, V = V0 c_p0 / c_solid
            dry = h["vol"][j, long] <= h["vol0"][j, long] * (c.cp0 / c.solid_fraction) * (1.0 + 1e-9)
            new = long[dry & (h["dry_seen"][j, long] == 0)]  # each such segment counted once, whatever the frames
            h["dry_seen"][j, new] = 1
            self.logs[j].dry_unsplit += len(new)
            long = long[~dry]
        if n + len(long) > self.C:  # room for every split first: a growth inside the loop would leave ``h``
            self._alloc(max(2 * self.C, n + len(long)))  # the old arrays (a split's halving lost, fluid made)
            h = self.h
        for i in long[::-1]:  # from the top down, so lower indices stay valid
            x = h["x"][j]
            mid = 0.5 * (x[i] + x[i + 1])
            half = {k: h[k][j, i] * 0.5 for k in ("vol", "vol0")}
            vals = {"x": mid, "v": 0.5 * (h["v"][j, i] + h["v"][j, i + 1]), "sig": h["sig"][j, i],
                    "G": h["G"][j, i], "theta": h["theta"][j, i], **half}
            if self.probing and h["probe_t"][j, i] > 0:  # its segment crossed the plane and was logged whole
                vals.update({k: h[k][j, i] for k in PROBE + PROBE_HOST})
            h["vol"][j, i] *= 0.5
            h["vol0"][j, i] *= 0.5
            self._insert(j, int(i) + 1, vals)
            self.logs[j].refined += 1

    def _prune(self, j: int):
        """Beads landed under a later landed bead carry no force any more (grounded, fixed, their
        segment ends on a fixed bead): drop all of the landed prefix but its last bead."""
        fr = self.h["frozen"][j, : self.n[j]]
        k = int(np.argmin(fr != 0)) if (fr == 0).any() else len(fr)
        drop = k - 1
        if drop <= 0:
            return
        n = int(self.n[j])
        for key in self.bead_keys + self.host_keys:
            a = self.h[key]
            a[j, : n - drop] = a[j, drop:n].copy()
        self.n[j] = n - drop

    def _record_landings(self, j: int):
        h, lg = self.h, self.logs[j]
        new = np.nonzero(h["frozen"][j, : self.n[j]] == 1)[0]
        for i in new:
            lg.landed_t.append(float(h["land_t"][j, i]))
            lg.landed_x.append(h["x"][j, i, :2].copy())
            lg.landed_v.append(h["land_v"][j, i].copy())
            lg.landed_a.append(float(h["land_a"][j, i]))
            lg.landed_cp.append(float(h["land_cp"][j, i]))
            lg.landed_vol0.append(float(h["vol0"][j, i]))
            lg.landed_id.append(int(h["id"][j, i]))
            if h["id"][j, i] == 0:
                lg.first_land = {"t": float(h["land_t"][j, i]), "speed": float(np.linalg.norm(h["land_v"][j, i])),
                                 "radius": float(h["land_a"][j, i]), "cp": float(h["land_cp"][j, i]),
                                 "x": h["x"][j, i, :2].copy()}
            h["frozen"][j, i] = 2  # logged

    def _record_probe(self, j: int):
        """Log jet j's new crossings of the probe plane (before pruning and refinement move beads)."""
        h, lg, n = self.h, self.logs[j], int(self.n[j])
        for i in np.nonzero((h["probe_t"][j, :n] > 0) & (h["probe_seen"][j, :n] == 0))[0]:
            lg.probe_t.append(float(h["probe_t"][j, i]))
            lg.probe_v.append(h["probe_v"][j, i].copy())
            lg.probe_a.append(float(h["probe_a"][j, i]))
            lg.probe_cp.append(float(h["probe_cp"][j, i]))
            lg.probe_vol0.append(float(h["vol0"][j, i]))
            lg.probe_id.append(int(h["id"][j, i]))
            h["probe_seen"][j, i] = 1

    def snapshot(self, j: int):
        """(x (n,3) m, a (n,) m jet radius at each bead, σ (n,) Pa of the segment above, v (n,3)) of jet j."""
        h, n = self.h, int(self.n[j])
        x = h["x"][j, :n]
        l = segment_lengths(x, self.nozzle[j])
        with np.errstate(divide="ignore"):
            a_seg = np.sqrt(h["vol"][j, :n] / (math.pi * l))
        if (l == 0).any():  # two beads landed on one spot: the radius of the segment before (a coil in place)
            last = np.maximum.accumulate(np.where(l > 0, np.arange(n), 0))
            a_seg = a_seg[last]
        a = a_seg.copy()
        a[1:] = 0.5 * (a_seg[1:] + a_seg[:-1])
        return x.copy(), a, h["sig"][j, :n].copy(), h["v"][j, :n].copy()

    # -- device ----------------------------------------------------------------------------------
    def _launch_lump(self):
        d = self.d
        self.wp.launch(lump, (self.J, self.C), inputs=[d["n"], self.params, d["vol"], d["vol0"], d["frozen"],
                                                         d["x"]], outputs=[d["m"], d["q"], d["soft"], d["q_noz"]],
                       device=self.device)

    def rate_stage(self, c, kin, kout):
        d = self.d
        self.wp.launch(coulomb_sources, (self.J, self.C), inputs=[
            d["x"], d[kin + "x"], c, d["dt"], d["n"], self.params, d["q"], d["frozen"], d["soft"]],
            outputs=[d["src"], d["src_soft"]], device=self.device)
        self.wp.launch(rates, (self.J, self.C), inputs=[
            d["x"], d["v"], d["sig"], d[kin + "x"], d[kin + "v"], d[kin + "s"], c, d["dt"], d["n"], self.params,
            d["q_noz"], d["m"], d["q"], d["vol"], d["G"], d["theta"], d["frozen"], d["soft"], d["src"],
            d["src_soft"]], outputs=[d[kout + "x"], d[kout + "v"], d[kout + "s"]], device=self.device)

    def bending_term(self):
        """The viscous bending's backward-Euler step on the velocities: (M + h D) v⁺ = M v assembled per bead
        (kernels/jet.py bending_assemble), solved by the sweep or by cyclic reduction (``bending_solver``)."""
        wp, d, dim = self.wp, self.d, (self.J, self.C)
        wp.launch(bending_assemble, dim, inputs=[d["dt"], d["n"], self.params, d["x"], d["v"], d["m"], d["frozen"],
                                                 d["vol"], d["G"], d["theta"]],
                  outputs=[d["bend_D"], d["bend_U1"], d["bend_U2"], d["bend_rhs"]], device=self.device)
        if self.bending_solver == "pcr":
            self._bending_pcr()
        else:
            wp.launch(bending_solve, self.J, inputs=[d["n"], self.params, d["frozen"], d["bend_D"], d["bend_U1"],
                                                     d["bend_U2"], d["bend_rhs"]], outputs=[d["v"]], device=self.device)

    def _bending_pcr(self):
        """The bending system solved by parallel cyclic reduction over bead pairs (kernels/chain_pcr.py)."""
        wp, d, dim = self.wp, self.d, (self.J, self.cs)
        wp.launch(bending_pack, dim, inputs=[d["n"], self.params, d["bend_D"], d["bend_U1"], d["bend_U2"], d["bend_rhs"],
                                             self.cs],
                  outputs=[d["pcr_Sa"], d["pcr_La"], d["pcr_Ua"], d["pcr_ba"], d["pcr_k"], d["pcr_m"]],
                  device=self.device)
        src, dst = "a", "b"
        for lev in range(self.pcr_levels):
            wp.launch(pcr_level, self.J * self.cs,
                      inputs=[d["pcr_S" + src], d["pcr_L" + src], d["pcr_U" + src], d["pcr_b" + src], d["pcr_k"],
                              d["pcr_m"], 1 << lev],
                      outputs=[d["pcr_S" + dst], d["pcr_L" + dst], d["pcr_U" + dst], d["pcr_b" + dst]],
                      device=self.device)
            src, dst = dst, src
        wp.launch(bending_pcr_finish, dim, inputs=[d["n"], self.params, d["frozen"], d["pcr_S" + src],
                                                   d["pcr_b" + src], self.cs], outputs=[d["v"]], device=self.device)

    def step(self):
        """One time step of every running jet (the ordered physics terms)."""
        wp, d, dim = self.wp, self.d, (self.J, self.C)
        if self.bending:  # backward Euler, split off before the explicit terms (first order in the step)
            self.bending_term()
        if self.integrator == "rk4":
            self.rate_stage(0.0, "z", "k0")
            self.rate_stage(0.5, "k0", "k1")
            self.rate_stage(0.5, "k1", "k2")
            self.rate_stage(1.0, "k2", "k3")
            wp.launch(rk4_combine, dim, inputs=[d["dt"], d["n"], d["frozen"]] + [
                d[f"k{s}{c}"] for s in range(4) for c in "xvs"], outputs=[d["x"], d["v"], d["sig"], d["err"]],
                device=self.device)
        else:
            self.rate_stage(0.0, "z", "k0")
            wp.launch(symplectic_update, dim, inputs=[d["dt"], d["dt_kick"], d["n"], d["frozen"], d["k0v"]],
                      outputs=[d["x"], d["v"], d["x_old"], d["err"]], device=self.device)
            wp.launch(maxwell_exact, dim, inputs=[d["dt"], d["n"], self.params, d["x_old"], d["x"], d["G"],
                                                    d["theta"], d["vol"]], outputs=[d["sig"]], device=self.device)
        if self.probing:
            wp.launch(probe, dim, inputs=[d["t"], d["dt"], d["n"], self.params, d["vol"], d["vol0"], d["x"], d["v"]],
                      outputs=[d["probe_t"], d["probe_v"], d["probe_a"], d["probe_cp"]], device=self.device)
        wp.launch(land, dim, inputs=[d["t"], d["dt"], d["n"], self.params, d["vol"], d["vol0"], d["x"], d["v"]],
                  outputs=[d["frozen"], d["land_t"], d["land_v"], d["land_a"], d["land_cp"], d["envelope"]],
                  device=self.device)
        wp.launch(ground, dim, inputs=[d["n"], d["frozen"]], outputs=[d["x"], d["v"]], device=self.device)
        if self.pumped:
            wp.launch(pump, self.J, inputs=[d["dt"], d["n"], self.params], outputs=[d["vol"], d["vol0"], d["sig"],
                                                                                    d["pump_work"]],
                      device=self.device)
        wp.launch(clock, self.J, inputs=[d["t"], d["dt"], d["n"]], outputs=[d["dt_kick"]], device=self.device)
        if self.evaporating:
            wp.launch(evaporate, dim, inputs=[d["dt"], d["n"], self.params, d["x"], d["v"], d["vol0"]],
                      outputs=[d["vol"], d["G"], d["theta"]], device=self.device)
        self._launch_lump()
        if self.step_insertion:
            wp.launch(hold_for_insertion, self.J, inputs=[d["x"], d["n"], self.params, d["frozen"]],
                      device=self.device)
        if self.bending and self.bending_hold:
            wp.launch(hold_for_bending, dim, inputs=[d["x"], d["v"], d["n"], self.params, d["frozen"], d["dt"]],
                      device=self.device)
        if self.stiffness_hold and self.auto_step:
            wp.launch(hold_for_stiffness, dim, inputs=[d["x"], d["vol"], d["G"], d["q"], d["m"], d["n"], self.params,
                                                        d["w2_lim"]], device=self.device)

    def graph(self, n: int):
        key = (n, self.C)
        g = self._graphs.get(key)
        if g is None:
            wp = self.wp
            load_kernels(self.device, lump, coulomb_sources, rates, rk4_combine,  # compile outside the capture
                         symplectic_update, bending_assemble, bending_solve, bending_pack, bending_pcr_finish, pcr_level,
                         hold_for_bending, hold_for_stiffness)
            with wp.ScopedCapture(device=self.device, force_module_load=False) as cap:
                for _ in range(n):
                    self.step()
            g = self._graphs[key] = cap.graph
        return g

    # -- frames ----------------------------------------------------------------------------------
    def _choose_steps(self):
        """Start a new frame for every running jet whose last one ended: its stable step from its current
        state (:func:`~warpfiber.jet.config.stable_dt_batch`, all such jets at once) and its frame's length,
        a power of two of steps keeping its newest bead's travel near a tenth of its insertion length
        (insertion is checked every step on the device, :func:`~warpfiber.kernels.jet.hold_for_insertion`:
        this only bounds the steps a jet held for its insertion waits). Each jet keeps its own frames, so a
        jet in a batch takes the steps, and meets the host, exactly as it does alone."""
        h = self.h
        new = [j for j, lg in enumerate(self.logs) if not lg.done and self.frame_left[j] == 0]
        auto = [j for j in new if self.cfgs[j].dt_fixed <= 0]
        for j in new:
            if self.cfgs[j].dt_fixed > 0:
                self.dt[j] = self.cfgs[j].dt_fixed
        if auto:
            mq = self._fetch(("m", "q"))
            m, q = mq["m"], mq["q"]
            # (all rows as views when every jet takes the automatic step, the common case: no copies)
            sel = slice(None) if len(auto) == self.J else auto
            self.dt[sel] = stable_dt_batch([self.cfgs[j] for j in auto], h["x"][sel], h["vol"][sel], h["G"][sel],
                                           h["theta"][sel], q[sel], m[sel], self.nozzle[sel], self.n[sel],
                                           h["v"][sel] if self.dt_reads_v else None)
        for j in new:
            c, n = self.cfgs[j], int(self.n[j])
            # the stiffest mode the frame's step allows, checked every step (hold_for_stiffness; 1 + 1e-9: the
            # device's ω² and the host's differ by rounding, and a segment that does not change, e.g. a landed one
            # setting the bound, must not end every frame after its first step)
            self.w2_lim[j] = 0.0 if c.dt_fixed > 0 else (STABILITY[c.integrator] * c.dt_safety * STIFFNESS_SLACK
                                                          / self.dt[j]) ** 2 * (1.0 + 1e-9)
            steps = 256
            vtop = float(np.linalg.norm(h["v"][j, n - 1]))
            if vtop > 0 and c.insertion:
                steps = min(steps, max(1, int(0.1 * c.insert_length / (vtop * self.dt[j]))))
            steps = 1 << (max(1, steps).bit_length() - 1)  # a power of two: few graphs to capture
            self.frame_steps[j] = self.frame_left[j] = steps
            self.frame_t0[j], self.frame_n0[j] = self.t[j], n
        self.d["dt"].assign(self.dt)
        # symplectic Euler's velocities live at the half steps: a frame's first kick spans (dt_prev + dt)/2, from the
        # last step's middle to this one's (0: a plain dt, as every later step of the frame; clock clears it, and a
        # jet mid-frame has run a step). With a plain dt a step that changes with the oscillation's phase pumps
        # energy into the mode (docs/jet.md, "The kick of a changing step";
        # tests/test_jet.py::test_a_changing_step_kicks_across_its_mean)
        if new:
            kick = np.zeros(self.J)
            for j in new:
                if self.mean_kick and self.dt_prev[j] > 0 and self.cfgs[j].integrator == "symplectic":
                    kick[j] = 0.5 * (self.dt_prev[j] + self.dt[j])
                self.dt_prev[j] = self.dt[j]
            self.d["dt_kick"].assign(kick)
        self.d["w2_lim"].assign(self.w2_lim)

    def _due(self, err: np.ndarray, jets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(due, split), (J,) bool each: which of ``jets`` (indices) have host terms after this frame that may do more than count
        steps — an error, a bead above the nozzle, a landing to record, beads to prune, an insertion or a
        segment to split due, a snapshot. Those jets at once, with a relative margin of 1e-9 on every
        distance test, so it may say yes where :meth:`_host_terms` then does nothing, never no where it
        would act (``audit_due`` checks that claim frame by frame); ``split``: which have a segment
        :meth:`refine` may split (or a dried one to count)."""
        out, split = np.zeros(self.J, bool), np.zeros(self.J, bool)
        if len(jets) == 0:
            return out, split
        sel = slice(None) if len(jets) == self.J else jets  # (views when every jet is due a look)
        h = {k: self.h[k][sel] for k in ("x", "frozen", "vol", "vol0", "dry_seen") + (
            ("probe_t", "probe_seen") if self.probing else ())}
        n, cfgs, err = self.n[sel], [self.cfgs[j] for j in jets], err[sel]  # (cfgs read each frame: tests swap one)
        z_thrown = np.array([c.distance + c.insert_length for c in cfgs])
        ins = np.array([c.insert_length if c.insertion else math.inf for c in cfgs])  # +inf: no insertion
        closure = np.array([c.insertion and c.top_closure == "jetspin" for c in cfgs])
        max_seg = np.array([c.max_segment for c in cfgs], dtype=float)
        w = max(2, int(n.max()))  # columns in use
        idx = np.arange(w)
        valid = idx[None, :] < n[:, None]
        fr, x = h["frozen"][:, :w], h["x"][:, :w]
        rows, nozzle = np.arange(len(jets)), self.nozzle[sel]
        top = np.maximum(n - 1, 0)
        lo = 1.0 - 1e-9
        due = (err != 0) | (np.where(valid, x[:, :, 2], -np.inf).max(axis=1) > z_thrown * lo)
        due |= ((fr == 1) & valid).any(axis=1)  # landed this frame
        if self.probing:  # crossed the probe plane this frame
            due |= ((h["probe_t"][:, :w] > 0) & (h["probe_seen"][:, :w] == 0) & valid).any(axis=1)
        due |= (n >= 2) & (fr[:, 0] != 0) & (fr[:, 1] != 0)  # a landed prefix to prune
        d_top = np.linalg.norm(x[rows, top] - nozzle, axis=1)
        d_prev = np.linalg.norm(x[rows, np.maximum(n - 2, 0)] - nozzle, axis=1)
        held = fr[rows, top] == HELD_STATE
        due |= closure & held & (n > 1) & (d_prev >= 2.0 * ins * lo)
        due |= closure & ~held & (d_top > 1.5 * ins * lo)
        due |= ~closure & (d_top > ins * lo)
        if np.isfinite(max_seg).any():
            long = segment_lengths_batch(h["x"], nozzle, np.maximum(n, 1), w) > max_seg[:, None] * lo
            long &= idx[None, :] < (n - 1)[:, None]
            long &= fr == 0
            # refine's own dry test, elementwise the same: a dried segment already counted leaves it nothing to do
            evap = np.array([c.evaporation for c in cfgs])[:, None]
            dry_k = np.array([c.cp0 / c.solid_fraction for c in cfgs])[:, None]
            dry = evap & (h["vol"][:, :w] <= h["vol0"][:, :w] * dry_k * (1.0 + 1e-9))
            split[sel] = long_j = (long & ~(dry & (h["dry_seen"][:, :w] != 0))).any(axis=1)
            due |= long_j
        due |= self.t[sel] >= self.next_snap[sel]
        out[sel] = due
        return out, split

    def frame(self) -> bool:
        """Advance the batch until the next running jet ends its own frame (its steps run, or it stopped
        for an insertion), then run the host terms of the jets that did; returns True while any jet still
        runs. ``at_boundary`` (J,) says which jets ended a frame (for a single jet: every call)."""
        self._choose_steps()
        live = np.array([not lg.done for lg in self.logs])
        if not live.any():
            self.at_boundary[:] = False
            return False
        m = int(self.frame_left[live].min())
        while m > 0:  # m steps as captured graphs of powers of two, queued without a host sync between
            p = 1 << (m.bit_length() - 1)
            self.wp.capture_launch(self.graph(p))
            self.frame_left[live] -= p
            m -= p
        err, held = self._download()  # (held: stopped on the device, an insertion or a step check; its frame ends here)
        self.at_boundary = live & ((self.frame_left == 0) | held)
        ended = np.flatnonzero(self.at_boundary)
        for o in self.observers:
            o.before_host(self, ended)
        due, split = self._due(err, ended)
        acted = False  # whether any jet's host terms ran (and may have changed its beads)
        for j in ended:
            lg, steps = self.logs[j], int(self.frame_steps[j])
            self.frame_left[j] = 0
            # the steps jet j ran: all of its frame's, or fewer if it stopped for an insertion
            ran = min(steps, int(round((self.t[j] - self.frame_t0[j]) / self.dt[j]))) if self.dt[j] > 0 else steps
            n_start = int(self.frame_n0[j])
            idle = not (due[j] or self._ending(j))
            if idle and not self.audit_due:
                self._count(j, ran, n_start)  # nothing else to do for this jet (a large batch's common case)
                continue
            before = self._row(j) if idle else None
            acted = True
            try:
                self._host_terms(j, ran, n_start, err[j], split[j])
                if idle and not self._same_row(before, self._row(j)):
                    raise RuntimeError(f"jet {j}: the host terms acted at t = {self.t[j]:.6g} s where JetBatch._due "
                                       "said nothing was due")
            except SimulationError as e:
                if self.fail_fast:
                    raise
                lg.error, lg.done, lg.t = str(e), True, float(self.t[j])  # the rest of the batch goes on
        self.upload(beads=acted)
        for o in self.observers:
            o.after_host(self, ended)
        return not all(lg.done for lg in self.logs)

    def _row(self, j: int):
        """Everything of jet j the host terms may change but the counters (for ``audit_due``)."""
        lg = self.logs[j]
        return ({k: self.h[k][j].copy() for k in self.h}, int(self.n[j]), float(self.next_snap[j]), lg.inserted,
                lg.refined, lg.dry_unsplit, len(lg.landed_t), len(lg.probe_t), lg.first_land is None, lg.done, lg.error, len(lg.snaps))

    @staticmethod
    def _same_row(a, b) -> bool:
        return a[1:] == b[1:] and all(np.array_equal(a[0][k], b[0][k], equal_nan=True) for k in a[0])

    def _count(self, j: int, steps: int, n_start: int):
        """Jet j's step, Coulomb-pair and pumped-volume counters after a frame of ``steps`` steps."""
        c, lg = self.cfgs[j], self.logs[j]
        lg.steps += steps
        lg.pairs += steps * n_start ** 2 * (4 if self.integrator == "rk4" else 1)
        if c.feed == "pump":
            lg.fed_volume += c.flow_rate * steps * self.dt[j]

    def _ending(self, j: int) -> bool:
        """Jet j has collected its window or run out of time (its host terms end or fail it)."""
        c, lg = self.cfgs[j], self.logs[j]
        return (lg.first_land is not None and self.t[j] >= c.stream_end(lg.first_land["t"])) or \
            self.t[j] > c.max_time

    def _host_terms(self, j: int, steps: int, n_start: int, err: int, split: bool = True):
        """After a frame, for jet j: the error word, landings, insertion, refinement (``split`` False: no
        segment to split before an insertion, :meth:`_due`), snapshots, the end."""
        c, lg = self.cfgs[j], self.logs[j]
        self._count(j, steps, n_start)
        if err:
            why = decode(err, {DeviceError.NAN: "a bead position, velocity or stress became NaN or infinite"})
            raise SimulationError(f"jet {j}: {'; '.join(why)} at t = {self.t[j] * 1e3:.4g} ms (dt = {self.dt[j]:.3g} s); "
                                  "use the automatic step (solver.dt_s = 0) or a smaller solver.dt_safety")
        n = int(self.n[j])
        if self.h["x"][j, :n, 2].max() > c.distance + c.insert_length:
            raise SimulationError(self.thrown_up_message(j))
        if self.probing:
            self._record_probe(j)
        self._record_landings(j)
        self._prune(j)
        n = int(self.n[j])
        if c.insertion and c.top_closure == "jetspin":
            self._jetspin_top(j)
        elif c.insertion and np.linalg.norm(self.h["x"][j, n - 1] - self.nozzle[j]) > c.insert_length:
            insert = self.split_at_nozzle if c.feed == "pump" else self.append_at_nozzle
            insert(j, 0.5 * c.insert_length)
        if self.audit_due or self.n[j] != n or split:  # (a new bead makes the old top segment an inner one)
            self.refine(j)
        if self.n[j] > c.max_beads:
            raise SimulationError(f"jet {j}: {self.n[j]} beads exceed jet.max_beads = {c.max_beads} at "
                                  f"t = {self.t[j] * 1e3:.4g} ms; raise it or coarsen jet.max_segment_um / "
                                  "jet.insert_length_um")
        if self.t[j] >= self.next_snap[j]:
            lg.snaps.append((float(self.t[j]),) + self.snapshot(j))
            self.next_snap[j] = self.t[j] + self._snap_interval(j)
        if lg.first_land is not None and self.t[j] >= c.stream_end(lg.first_land["t"]):
            lg.done = True
            lg.t = float(self.t[j])
            lg.snaps.append((float(self.t[j]),) + self.snapshot(j))
        elif self.t[j] > c.max_time and lg.first_land is not None:  # landed, but the window outlasts the limit
            raise SimulationError(
                f"jet {j}: the stream window (from {c.stream_t0(lg.first_land['t']) * 1e3:.4g} ms, jet.stream_start = "
                f"\"{c.stream_start}\", for jet.collect_ms = {c.collect_time * 1e3:g} ms) does not end within "
                f"jet.max_time_ms = {c.max_time * 1e3:g} ms; raise jet.max_time_ms or shorten the window")
        elif self.t[j] > c.max_time:
            raise SimulationError(
                f"jet {j}: the leading bead did not reach the collector within jet.max_time_ms = "
                f"{c.max_time * 1e3:g} ms (it is at z = {self.h['x'][j, 0, 2] * 1e2:.3g} cm of "
                f"{c.distance * 1e2:g} cm); the field may be too weak for this viscosity, or raise max_time_ms")

    def thrown_up_message(self, j: int) -> str:
        """What a bead above the nozzle's height was, and what to change (the message of the error)."""
        c, h, n = self.cfgs[j], self.h, int(self.n[j])
        x, a = self.snapshot(j)[:2]
        k = int(np.argmax(x[:, 2]))
        r = float(np.hypot(*(x[k, :2] - self.nozzle[j, :2])))
        where = (f"bead {k} of {n}, {r * 1e2:.3g} cm from the nozzle axis, thread radius {a[k] * 1e6:.3g} µm, "
                 f"moving up at {h['v'][j, k, 2]:.3g} m/s")
        if c.charge_ratio > 1.0:
            why = (f"its start carries {c.charge_ratio:.3g}× the charge per length a column at the needle's potential "
                   "can hold, 2π ε₀ V₀/ln(2H/a₀), so its own repulsion outruns the field: lower "
                   "jet.charge_density_C_L or start thinner (jet.nozzle_radius_um); docs/jet.md, 'The charge a jet "
                   "can carry'")
        elif r > 20 * c.insert_length and n - k > 5:
            why = ("a whipping loop far from the nozzle was flung above its height: thin threads that keep flowing "
                   "once dry are drawn out and split into charged fragments; make dried threads elastic "
                   "(jet.solid_modulus_Pa, e.g. 1e7) or coarsen jet.max_segment_um; docs/jet.md, 'Dry fibres and "
                   "solid threads'")
        else:
            why = (f"the jet's top was pushed back, with a charge within the bound ({c.charge_ratio:.3g}× 2π ε₀ V₀/"
                   "ln(2H/a₀)): coarsen jet.insert_length_um or jet.max_segment_um" +
                   ("" if c.needle_radius > 0 else ", or hold the jet's top with the needle's field "
                                                    "(jet.needle_radius_um)") + "; docs/jet.md, 'A jet that converges'")
        return (f"jet {j}: a bead was pushed back up past the nozzle at t = {self.t[j] * 1e3:.4g} ms ({where}): "
                f"{why}")

    def _snap_interval(self, j):
        c = self.cfgs[j]
        if c.snapshot_interval > 0:
            return c.snapshot_interval
        # about 50 snapshots over a flight, from the free-fall time under the field alone
        a = c.charge_density * c.field / c.density
        return math.sqrt(2 * c.distance / a) / 50.0

    def run(self, progress=None):
        while self.frame():
            if progress is not None:
                progress(self)
        return self.logs

    def run_until(self, t_end: float):
        """Frames until every jet has finished, failed, or flown ``t_end`` (s); a jet that reaches t_end
        stops there (done, no error): a fixed flight time for benchmarks, whatever the landings."""
        while not all(lg.done for lg in self.logs):
            self.frame()
            stopped = False
            for j, lg in enumerate(self.logs):
                if not lg.done and self.at_boundary[j] and self.t[j] >= t_end:  # (as alone: at its frame's end)
                    lg.done, lg.t, stopped = True, float(self.t[j]), True
            if stopped:
                self.upload(beads=False)  # holds the jets just stopped (n = 0 on the device)
        return self.logs
