"""The mat engine: fibres placed, stepped in frames, frozen, one after another (or K in flight).

:class:`MatEngine` owns the frozen :class:`~.deposit.Deposit`, the mobile chains' ``ChainModel``
(one slot per fibre in flight) and their ``ChainSolver``; for each fibre it places it horizontally
at a random position and in-plane angle just above whatever lies under it (:meth:`place`), runs
frames of steps (:meth:`frame`) until every bead is slower than the rest speed, and freezes it.
The result is assembled in :mod:`.result`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..checkpoint import rng_state, set_rng_state
from ..errors import BadInputError, SimulationError, StaleListError
from ..progress import Progress
from ..safety import warn
from .config import MatConfig
from .deposit import Deposit
from .shapes import curly_fiber, straight_fiber
from .solver import ChainModel, ChainSolver, FrozenContactList, MobileContactList
from .step import StepControl
from ..kernels.heightmap import column_blocked, footprint_height, mobile_footprint_height

#: a fibre still in flight after this many times the mean steps of the fibres frozen so far (once 10 are) is reported
#: on stderr, once: it may be one that never comes to rest and runs to solver.max_settle_time_s (measured: seed 4 of
#: the 1 mm² spacer medium on a GPU, whose last fibre ran > 7 min past 120× the mean; docs/filtration.md)
SLOW_FIBRE_FACTOR = 20
SLOW_FIBRE_REPORTS = 5  # at most this many such lines a run


class FlightSlots:
    """Per slot of the fibres in flight (arrays of ``k``): ``on`` (in flight?), ``steps`` since placed,
    ``base`` time since placed and ``still`` time slower than the rest speed (both in base steps of
    cfg.dt: exact integers), ``zmax`` escape height (m), ``seq`` placement order (who yields to whom:
    kernels/contact.py ``mobile_share``), ``fiber`` the index of its fibre (a polydisperse mat's
    diameter: ``MatConfig.fiber``)."""

    NAMES = ("on", "steps", "base", "still", "zmax", "seq", "fiber")

    def __init__(self, k: int):
        self.on = np.zeros(k, bool)
        self.steps = np.zeros(k, np.int64)
        self.base = np.zeros(k, np.int64)
        self.still = np.zeros(k, np.int64)
        self.zmax = np.zeros(k)
        self.seq = np.zeros(k, np.int64)
        self.fiber = np.zeros(k, np.int64)

    def arrays(self) -> dict:
        """The checkpoint's ``slot_*`` arrays."""
        return {f"slot_{n}": (getattr(self, n).astype(np.int32) if n == "on" else getattr(self, n).copy())
                for n in self.NAMES}

    @classmethod
    def from_arrays(cls, arrays: dict) -> "FlightSlots":
        f = cls(len(arrays["slot_on"]))
        for n in cls.NAMES:
            if f"slot_{n}" in arrays:  # (slot_fiber: checkpoints before polydisperse mats lack it; all fibres alike)
                setattr(f, n, arrays[f"slot_{n}"].astype(bool) if n == "on" else arrays[f"slot_{n}"].copy())
        return f


class MatEngine:
    """Fibre-by-fibre deposition with up to ``fibers_in_flight`` fibres falling at once.

    Slot s of the mobile chains holds one fibre in flight. A fibre is placed just above whatever
    lies under it (the deposit and the fibres in flight), falls, touches, comes to rest (every
    bead slower than the rest speed, frame after frame, for the rest window; a bead's speed over a
    frame is its displacement over the frame / the frame's time) and freezes on its own; its slot is then
    refilled with the next fibre. Fibres in flight meet through the mobile contact list; a younger
    fibre lying on an older one takes the whole correction and the older none, as in serial
    deposition, where the younger did not exist while the older settled (an older one that comes
    down onto a younger one shares it: ``kernels/contact.py`` ``mobile_share``). Letting both yield
    always pressed the older, still sagging fibres down and made 80 µm ps-mats ~18 % thinner at 4 in
    flight. With one slot this is the dissertation's strictly serial deposition;
    ``tools/mat_integrators.py --in-flight`` measures what more slots do to the statistics
    (docs/performance.md).
    """

    #: the frozen-neighbour list's margin, in fibre diameters (0: no list, every bead walks the hash grid
    #: every step; the same contacts either way, ``solver.FrozenContactList``)
    frozen_list_margin = 0.25
    #: size the mobile contact list's margin each frame from how fast the fibres in flight moved in the
    #: last one (False: the margin of an arriving fibre, ~3 d_f, every frame)
    adaptive_list_margin = True

    def __init__(self, cfg: MatConfig, device: str):
        self.cfg, self.device = cfg, device
        self.query_radius = cfg.contact_query_radius
        self.deposit = Deposit(cfg.lx, cfg.ly, cfg.deposit_beads, self.query_radius, hcell=0.5 * cfg.d_min,
                               device=device)
        self.shape = curly_fiber if cfg.shape == "curly" else straight_fiber
        self.slots = int(max(1, min(cfg.fibers_in_flight, cfg.n_fibers)))
        if cfg.polydisperse:
            # fibres of different bead counts: each slot has room for the most beads, the rest idle
            # (ChainModel.slots); chain 2s is slot s's fibre
            self.cap, self.cps = cfg.max_beads + 1, 2
            self.model = ChainModel.slots(self.slots, self.cap, cfg.radius, device)
        else:
            template = self.shape(cfg, np.random.default_rng(0))
            self.model = ChainModel.from_polylines([template] * self.slots, [cfg.radius] * self.slots, device)
            self.cap, self.cps = cfg.n_beads, 1
        #: per slot: the configuration of its fibre (diameter, κ_s, beads: MatConfig.fiber)
        self.slot_cfg = [cfg.fiber(0)] * self.slots
        mobile = None
        frame_steps = cfg.check_every
        # a curl can meet itself, fibres in flight together each other (a straight fibre is shorter
        # than the domain, so alone it needs no list)
        if cfg.shape == "curly" or self.slots > 1:
            # frames short enough that an arriving fibre falls at most one diameter in one: the
            # list's margin (twice the travel, plus d_f) then stays ~3 d_f
            frame_steps = max(1, min(cfg.check_every, int(cfg.d_min / (cfg.velocity * cfg.dt))))
            frame = frame_steps * cfg.dt
            margin = 2.0 * (cfg.velocity + cfg.field_accel * frame) * frame + cfg.d_max
            reach = 2 * cfg.spacing_max + cfg.d_max
            if reach + margin >= 0.5 * min(cfg.lx, cfg.ly):
                why = "a curly fibre" if cfg.shape == "curly" else "fibres in flight together"
                raise BadInputError(
                    f"the domain is too small for {why}: their contact list reaches {1e6 * (reach + margin):.3g} µm, "
                    f"which must be under half the domain; use a domain of at least "
                    f"{2e6 * (reach + margin) * 1.01:.0f} µm" + ("" if cfg.shape == "curly" else
                                                                 " or solver.fibers_in_flight = 1"),
                    key="domain.size_um")
            mobile = MobileContactList(self.model, cfg.lx, cfg.ly, reach, margin, search=cfg.contact_search)
        frozen = None
        fl_margin = self.frozen_list_margin * cfg.d_max
        # the list is only a shortcut: a domain too small for its radius walks the grid (same contacts)
        if cfg.contact_search == "grid" and fl_margin > 0.0 and self.query_radius + fl_margin < 0.5 * min(cfg.lx, cfg.ly):
            frozen = FrozenContactList(self.model, self.deposit, fl_margin)
        self.solver = ChainSolver(self.model, self.deposit, cfg.ks, cfg.kd, (0.0, 0.0, -cfg.field_accel),
                                  cfg.dt, cfg.contact_search, cfg.friction, mobile, cfg.integrator,
                                  cfg.theta, None if cfg.implicit_solver == "auto" else cfg.implicit_solver,
                                  frozen, cfg.position_friction)
        self.rng = np.random.default_rng(cfg.seed)
        # the step: cfg.dt · 2**level, level 0 while anything in flight is fast (.step.StepControl)
        self.step = StepControl(cfg.dt, cfg.dt_levels, frame_steps, cfg.check_every, cfg.velocity,
                                cfg.field_accel)
        self.dt_max = cfg.dt
        self.flight = FlightSlots(self.slots)  # the slots of the fibres in flight
        self.n_placed = 0
        self._set_active()
        self.n_spawned = 0  # fibres drawn so far
        self.pending = []  # spacer positions (x, y) drawn but not yet released (their column is busy)
        self.settle_steps = []
        self.settle_beads = []  # beads of each frozen fibre (polydisperse: not all alike)
        self.max_pen = 0.0
        self.n_unsettled = 0
        self.n_rewinds = 0  # frames voided and run again shorter (StaleListError)
        self.slow_reported = set()  # placement numbers (FlightSlots.seq) of the fibres reported slow
        self._mean_n, self._mean_steps = -1, 0.0  # the mean settling steps, of how many fibres (_report_slow)
        self.v_last = cfg.velocity  # the fastest bead in flight over the last frame (m/s): list_margin
        self.elapsed_s = 0.0  # engine time of earlier sessions of a resumed run
        self._t0 = time.perf_counter()
        self._boundary = self._boundary_state()

    def engine_seconds(self) -> float:
        """Wall seconds spent in this engine, earlier sessions of a resumed run included."""
        return self.elapsed_s + time.perf_counter() - self._t0

    # -- placing, stepping and freezing fibres --------------------------------------------------
    def _set_active(self, seq=None):
        """The solver's active chains (and release order) from the slots: chain cps·s is slot s's fibre."""
        on = np.zeros(self.model.n_chains, bool)
        on[::self.cps] = self.flight.on
        if seq is not None:
            full = np.zeros(self.model.n_chains, np.int64)
            full[::self.cps] = seq
            seq = full
        self.solver.set_active(on, seq)

    def place(self, slot: int, pts: np.ndarray, fiber: int = 0):
        """Put ``pts`` into ``slot``, lifted so the fibre's lowest point is a small gap above the
        deposit and any fibre in flight under it, moving down at the deposition velocity. ``fiber``:
        its index (a polydisperse mat's diameter and κ_s: ``MatConfig.fiber``)."""

        wp = self.solver.wp
        dep, st, m = self.deposit, self.solver.state, self.model
        cfg = self.cfg.fiber(fiber)
        a, b = slot * self.cap, slot * self.cap + len(pts)
        if self.cfg.polydisperse:
            # a straight fibre's rest shape as the monodisperse engine takes it (the seed-0 template), so
            # equal diameters give the monodisperse mat bit for bit; a curly one's is its own centreline
            m.set_slot(slot, pts if cfg.shape == "curly" else self.shape(cfg, np.random.default_rng(0)), cfg.radius)
            self.solver.layout_changed()
            self.solver.set_ks(self.cps * slot, cfg.ks)
        elif cfg.shape == "curly":
            m.set_rest_shape([pts], slot)
        self.slot_cfg[slot] = cfg
        v = np.zeros_like(pts)
        v[:, 2] = -cfg.velocity
        st.x[a:b].assign(np.ascontiguousarray(pts, np.float64))
        st.v[a:b].assign(v)
        floor = wp.zeros(1, dtype=wp.float32, device=self.device)
        wp.launch(footprint_height, b - a, inputs=[st.x[a:b], m.radius[a:b], dep.hcell, dep.nx, dep.ny,
                                                   dep.hmap], outputs=[floor], device=self.device)
        if self.flight.on.any():
            wp.launch(mobile_footprint_height, b - a,
                      inputs=[st.x, m.radius, m.chain, self.solver.chain_on, a, b, m.n, dep.lx, dep.ly],
                      outputs=[floor], device=self.device)
        z0 = float(floor.numpy()[0])
        gap = 0.1 * cfg.diameter
        pts = pts.copy()
        pts[:, 2] = z0 + gap + cfg.radius + (pts[:, 2] - pts[:, 2].min())
        st.x[a:b].assign(pts)
        self.flight.on[slot] = True
        self.flight.steps[slot] = self.flight.base[slot] = self.flight.still[slot] = 0
        self.step.reset()  # it arrives at the deposition velocity
        self.v_last = cfg.velocity
        self.flight.zmax[slot] = z0 + gap + cfg.radius + max(cfg.lx, cfg.ly)
        self.flight.seq[slot] = self.n_placed
        self.flight.fiber[slot] = fiber
        self.n_placed += 1
        self._set_active(self.flight.seq)
        self.solver.set_escape_height(float(self.flight.zmax[self.flight.on].max()))

    @property
    def level(self) -> int:
        """The current step level (:class:`~.step.StepControl`)."""
        return self.step.level

    def frame(self):
        """One frame of ``step.frame_len()`` steps of ``step.dt``; updates each slot's step and rest
        counters and picks the next frame's step."""
        cfg, step = self.cfg, self.step
        n, dt = step.frame_len(), step.dt
        margin = self.list_margin(n * dt)
        while True:
            try:
                speed, pen = self.solver.advance(n, dt, margin)
                break
            except StaleListError as e:
                # a bead outran the contact list's margin (a stiff fibre springing loose): void the
                # frame and run it again at the base step over half its time, down to one step
                if n == 1 and step.level == 0:
                    raise SimulationError(f"{e}{self.impact_hint()}") from None
                self.solver.rewind(n)
                n = step.rewind(n)
                dt = step.dt
                margin = None  # the largest margin, an arriving fibre's
                self.n_rewinds += 1
            except SimulationError as e:
                raise SimulationError(f"{e}{self.impact_hint()}") from None
        self.max_pen = max(self.max_pen, pen)
        self.dt_max = max(self.dt_max, dt)
        on = self.flight.on
        self.flight.steps[on] += n
        self.flight.base[on] += n << step.level
        # at rest: no bead got further than rest_speed × the frame's time from where it began it
        # (the end-of-frame speed would also see the per-step pull that the contacts take back,
        # ~a·dt: a longer step could then never pass)
        travel = self.solver.travel_speed[::self.cps]
        speed = speed[::self.cps]
        slow = travel < cfg.rest_speed
        self.flight.still[on & slow] += n << step.level
        self.flight.still[on & ~slow] = 0
        self.v_last = float(np.maximum(speed, travel)[on].max(initial=0.0))
        self.choose_level(self.v_last)

    def list_margin(self, t: float):
        """The mobile contact list's margin (m) for a frame of ``t`` (s): four times how far a bead may go
        at twice the last frame's fastest speed plus what the field adds (the list holds while no bead
        moves more than half the margin relative to the others: a factor 2 either way), plus d_f / 4; at
        most an arriving fibre's margin (None: that one). A bead that outruns it voids the frame (rewind)."""
        if not self.adaptive_list_margin or self.solver.mobile_contacts is None:
            return None
        cfg = self.cfg
        return 4.0 * (2.0 * self.v_last + cfg.field_accel * t) * t + 0.25 * cfg.d_max

    def choose_level(self, v: float):
        """The next frame's step level from ``v`` (m/s), the fastest bead in flight over this frame
        (the larger of its speed at the end and its mean speed): :meth:`~.step.StepControl.choose`."""
        self.step.choose(v)

    def freeze_settled(self) -> int:
        """Freeze every fibre in flight that came to rest (or ran out of time), in slot order;
        returns how many."""
        cfg = self.cfg
        max_steps = int(math.ceil(cfg.max_settle_time / cfg.dt))
        done = 0
        for s in np.flatnonzero(self.flight.on):
            fc = self.slot_cfg[s]
            rest_steps = int(math.ceil(fc.rest_window / cfg.dt))  # base steps, of this fibre's diameter
            if self.flight.still[s] >= rest_steps or self.flight.base[s] >= max_steps:
                if self.flight.still[s] < rest_steps:
                    self.n_unsettled += 1
                self.settle_steps.append(int(self.flight.steps[s]))
                self.settle_beads.append(fc.n_beads)
                self.deposit.freeze(self.solver.mobile(), s * self.cap, fc.n_beads)
                self.flight.on[s] = False
                done += 1
        if done:
            self._set_active()
        self._report_slow(max_steps)
        return done

    def _report_slow(self, max_steps: int):
        """One stderr line for each fibre in flight past SLOW_FIBRE_FACTOR × the mean steps of the fibres frozen so
        far (at most SLOW_FIBRE_REPORTS a run): what it costs, and the key that bounds it. Reports only."""
        n = len(self.settle_steps)
        if n < 10 or len(self.slow_reported) >= SLOW_FIBRE_REPORTS:
            return
        if n != self._mean_n:  # (the mean only changes when a fibre freezes)
            self._mean_n, self._mean_steps = n, float(np.mean(self.settle_steps))
        on = self.flight.on & (self.flight.steps > SLOW_FIBRE_FACTOR * self._mean_steps)
        for s in np.flatnonzero(on):
            seq = int(self.flight.seq[s])
            if seq in self.slow_reported or len(self.slow_reported) >= SLOW_FIBRE_REPORTS:
                continue
            self.slow_reported.add(seq)
            left = max(0, max_steps - int(self.flight.base[s])) >> self.step.level  # steps at the current step
            warn(f"fibre {seq} has been in flight for {int(self.flight.steps[s]):,} steps, "
                 f"{self.flight.steps[s] / self._mean_steps:.0f}x the mean of the {n} fibres at rest so far; it is "
                 f"frozen as it is (counted in n_unsettled) if it has not come to rest by solver.max_settle_time_s = "
                 f"{self.cfg.max_settle_time * 1e3:.3g} ms (up to ~{left:,} more steps at this step); a smaller "
                 "solver.max_settle_time_s bounds it sooner")

    def impact_hint(self) -> str:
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
        hint = (f"; similarity groups of this fibre: impact v/(d_f √κ_s) = {imp:.2g}, damping κ_d/(2√κ_s) = "
                f"{zeta:.2g}, pull a d_f/v² = {pull:.2g} (the bundled 3 µm PS mat: ≤ 0.02, ≥ 0.01, 8e-4). A "
                "rebound means high impact, low damping or low pull: scale fibers.spring_N_m_kg ∝ 1/d_f², "
                "fibers.damping_N_s_m_kg and fibers.field_force_N_kg ∝ 1/d_f to keep them")
        if self.slots > 1:
            # measured: pcl-curly-mat at 16 in flight throws its top curls back up (docs/performance.md)
            hint += (f"; {self.slots} fibres are in flight (solver.fibers_in_flight): fibres stacked over one "
                     "another land onto fibres still moving, and a stack of lightly damped curls can throw its "
                     "top ones back up; solver.fibers_in_flight = 1 deposits them one after another")
        return hint

    def deposit_one(self):
        """Deposit the next random fibre on its own (no other fibre in flight)."""
        self.deposit_fiber(self.shape(self.cfg, self.rng))

    def deposit_fiber(self, pts: np.ndarray):
        """Drop a fibre with centreline ``pts`` ((n_beads, 3), m; z relative to its lowest point,
        0 for a flat fibre) from just above the deposit under it, integrate until it is at rest, and
        freeze it, with no other fibre in flight. The centreline is also the fibre's rest shape."""
        if self.flight.on.any():
            raise RuntimeError("deposit_fiber needs every slot idle")
        self.place(0, pts)
        while self.flight.on[0]:
            self.frame()
            self.freeze_settled()

    # -- spacers --------------------------------------------------------------------------------
    def _column_busy(self, x: float, y: float) -> bool:
        """Whether a fibre in flight lies in the column of a spacer released at (x, y) (m)."""

        if not self.flight.on.any():
            return False
        wp, m = self.solver.wp, self.model
        out = wp.zeros(1, dtype=wp.int32, device=self.device)
        wp.launch(column_blocked, m.n, inputs=[self.solver.state.x, m.radius, m.chain, self.solver.chain_on,
                                                 wp.vec3d(x, y, 0.0), 0.5 * self.cfg.spacer_diameter,
                                                 self.cfg.lx, self.cfg.ly], outputs=[out], device=self.device)
        return bool(out.numpy()[0])

    def release_spacers(self, due: int):
        """Release spacers in order until ``due`` have been drawn: each at a uniform random position,
        freezing where it first touches the deposit; one whose column holds a fibre in flight waits
        (with every later one) until the column is clear, since it would have met that fibre."""
        cfg = self.cfg
        while self.deposit.n_sp + len(self.pending) < due:
            self.pending.append(tuple(self.rng.uniform((0.0, 0.0), (cfg.lx, cfg.ly))))
        while self.pending and not self._column_busy(*self.pending[0]):
            x, y = self.pending.pop(0)
            self.deposit.drop_sphere(x, y, 0.5 * cfg.spacer_diameter)

    def drop_spacer(self):
        """Release one spacer at a uniform random position; it freezes where it first touches."""
        self.release_spacers(self.deposit.n_sp + 1)

    # -- the run --------------------------------------------------------------------------------
    def _fill(self):
        """Release the spacers due and refill idle slots with the next fibres, in order. Before
        fibre i, round(n_spacers · (i + ½) / n_fibers) spacers have been released; a spacer waiting
        for its column holds back the next fibre too."""
        cfg = self.cfg
        n_f, n_s = cfg.n_fibers, cfg.n_spacers
        for s in range(self.slots):
            if self.flight.on[s] or self.n_spawned >= n_f:
                continue
            self.release_spacers(round(n_s * (self.n_spawned + 0.5) / n_f))
            if self.pending:
                return
            self.place(s, self.shape(cfg.fiber(self.n_spawned), self.rng), self.n_spawned)
            self.n_spawned += 1
        if self.n_spawned >= n_f:
            self.release_spacers(n_s if not self.flight.on.any() else self.deposit.n_sp + len(self.pending))

    def run(self, progress=False, checkpointer=None):
        """Deposit ``n_fibers`` fibres and ``n_spacers`` spacers (see :meth:`_fill`). Continues
        from a restored snapshot; ``checkpointer.tick(self)`` is called after every frame that
        froze or released something."""
        cfg = self.cfg
        with Progress(cfg.n_fibers, "fibre", enabled=progress, desc="depositing", initial=self.deposit.n_bodies) as bar:
            while True:
                self._fill()
                self._boundary = self._boundary_state() if checkpointer is not None else self._boundary
                if checkpointer is not None:
                    checkpointer.tick(self)
                if not self.flight.on.any():
                    break
                while True:
                    self.frame()
                    n = self.freeze_settled()
                    if n:  # (steps and fibres frozen unsettled: a run that crawls says why as it goes)
                        bar.update(n, steps=self.solver.steps, unsettled=self.n_unsettled)
                        break
        self._boundary = self._boundary_state()

    # -- checkpoints (warpfiber.checkpoint) ---------------------------------------------------
    def _boundary_state(self):
        """Host copies of what changes between two frames; of the frozen deposit, which only
        grows, just its counts (read back at save time)."""

        st, m, dep = self.solver.state, self.model, self.deposit
        meta = {"rng": rng_state(self.rng), "steps": self.solver.steps, "settle_steps": list(self.settle_steps),
                "settle_beads": list(self.settle_beads),
                "n": dep.n, "n_bodies": dep.n_bodies, "n_sp": dep.n_sp,
                "max_pen": self.max_pen, "n_unsettled": self.n_unsettled, "n_spawned": self.n_spawned,
                "pending": [list(p) for p in self.pending], "slots": self.slots, "n_placed": self.n_placed,
                "dt_level": self.step.level, "dt_max": self.dt_max, "n_rewinds": self.n_rewinds,
                "v_last": self.v_last}
        arrays = {"fly_x": st.x.numpy().copy(), "fly_v": st.v.numpy().copy(), "fly_rest1": m.rest1.numpy().copy(),
                  "fly_rest2": m.rest2.numpy().copy(), **self.flight.arrays()}
        return meta, arrays

    def snapshot(self):
        """(meta, arrays) of the last boundary: the frozen deposit, the fibres in flight, the random
        generator's state and the counters."""
        meta, fly = self._boundary
        # a Ctrl-C between a freeze and the next boundary: the deposit as it was at the boundary
        arrays = {**self.deposit.snapshot(meta["n"], meta["n_sp"]), **fly}
        return {**meta, "elapsed_s": self.engine_seconds()}, arrays

    def restore(self, meta, arrays):
        """Continue from a :meth:`snapshot` (a checkpoint of the same scene)."""
        wp, dep = self.solver.wp, self.deposit
        if meta.get("slots", 1) != self.slots or "slot_base" not in arrays:
            raise SimulationError("the checkpoint was written with another number of fibres in flight "
                                  "(solver.fibers_in_flight) or by an older version; run without --resume")
        dep.restore(meta["n"], meta["n_bodies"], meta["n_sp"], arrays)
        st, mod = self.solver.state, self.model
        self.flight = FlightSlots.from_arrays(arrays)
        if self.cfg.polydisperse:  # each slot's layout, radius and κ_s from its fibre (rest lengths below)
            for s in range(self.slots):
                fc = self.cfg.fiber(int(self.flight.fiber[s]))
                self.model.set_slot(s, np.zeros((fc.n_beads, 3)), fc.radius)
                self.solver.set_ks(self.cps * s, fc.ks)
                self.slot_cfg[s] = fc
            self.solver.layout_changed()
        st.x.assign(arrays["fly_x"])
        st.v.assign(arrays["fly_v"])
        mod.rest1.assign(arrays["fly_rest1"])
        mod.rest2.assign(arrays["fly_rest2"])
        self.step.level, self.dt_max, self.n_rewinds = meta["dt_level"], meta["dt_max"], meta.get("n_rewinds", 0)
        self.v_last = meta.get("v_last", self.cfg.velocity)  # older checkpoints: an arriving fibre's margin
        self.n_placed = meta["n_placed"]
        self._set_active(self.flight.seq)
        if self.flight.on.any():
            self.solver.set_escape_height(float(self.flight.zmax[self.flight.on].max()))
        set_rng_state(self.rng, meta["rng"])
        self.solver.steps = meta["steps"]
        self.settle_steps = list(meta["settle_steps"])
        self.settle_beads = list(meta.get("settle_beads", [self.cfg.n_beads] * len(self.settle_steps)))
        self.max_pen, self.n_unsettled = meta["max_pen"], meta["n_unsettled"]
        self.n_spawned, self.pending = meta["n_spawned"], [tuple(p) for p in meta["pending"]]
        self.elapsed_s = meta["elapsed_s"]
        self._boundary = self._boundary_state()
        wp.synchronize_device(self.device)
