"""The mobile bodies' model, state and solver.

- :class:`ChainModel` — static topology of the incoming chains on the device: chain index ranges,
  rest lengths to the 1st/2nd neighbours, bead radii (what the integrator never changes).
- :class:`ChainState` — what the integrator changes: positions and velocities (float64: at
  mm-scale coordinates and sub-ns steps a float32 position could not move).
- :class:`ChainSolver` — ``step`` is the ordered list of physics terms: (1) Kelvin–Voigt chain
  forces + body force, integrated by symplectic Euler (explicit, the step bounded by the stiffest
  bond) or the linearly implicit θ-method (its system solved by one block-LDLᵀ sweep per chain on
  the CPU, by parallel cyclic reduction on a GPU; the step bounded by the contacts);
  (2) non-penetration against deposit, substrate and the other mobile segments nearby.
  ``advance(n)`` replays ``n`` steps captured as one graph (CPU and CUDA), then reads the
  frame's statistics and error word once.
"""

from __future__ import annotations

import numpy as np

from ..device import init_warp, load_kernels
from ..errors import SimulationError, StaleListError
from ..kernels.chain import chain_max_speed, chain_max_travel, integrate_chains
from ..kernels.chain_implicit import implicit_chains
from ..kernels.chain_pcr import Blk, V6, pcr_assemble, pcr_finish, pcr_level
from ..kernels.contact import project_contacts
from ..kernels.errors import DeviceError, decode
from ..kernels.frozen_list import MAX_ELEMENTS, FrozenList, build_frozen_list
from ..kernels.mobile_list import build_mobile_list
from ..kernels.periodic import wrap_points


class ChainModel:
    """Static topology of ``n`` mobile beads laid out chain after chain.

    Args:
        first, last: (n,) int, index range (inclusive) of each bead's chain.
        rest1: (n,) m, rest length of bond (i, i+1) (unused at a chain's end).
        rest2: (n,) m, rest length of bond (i, i+2).
        radius: (n,) m.
    """

    def __init__(self, first, last, rest1, rest2, radius, device):
        wp = init_warp()
        self.n = len(first)
        self.device = device
        self.first = wp.array(np.asarray(first, np.int32), dtype=wp.int32, device=device)
        self.last = wp.array(np.asarray(last, np.int32), dtype=wp.int32, device=device)
        self.rest1 = wp.array(np.asarray(rest1, np.float64), dtype=wp.float64, device=device)
        self.rest2 = wp.array(np.asarray(rest2, np.float64), dtype=wp.float64, device=device)
        self.radius = wp.array(np.asarray(radius, np.float64), dtype=wp.float64, device=device)
        heads = np.flatnonzero(np.asarray(first) == np.arange(self.n))
        #: (n_chains + 1,) int32: first bead of each chain, then n (the implicit solve's chains)
        self.starts_np = np.append(heads, self.n).astype(np.int32)
        self.starts = wp.array(self.starts_np, dtype=wp.int32, device=device)
        self.n_chains = len(heads)
        #: (n,) int32: each bead's chain index
        self.chain = wp.array(np.repeat(np.arange(self.n_chains), np.diff(self.starts_np)).astype(np.int32),
                              dtype=wp.int32, device=device)

    @staticmethod
    def rest_lengths(chains):
        """(rest1, rest2) (n,) m: bond lengths to the next and next-but-one bead of polylines laid
        out chain after chain (zero where a chain ends)."""
        d1, d2 = [], []
        for pts in chains:
            m = len(pts)
            a, b = np.zeros(m), np.zeros(m)
            if m > 1:
                a[:-1] = np.linalg.norm(pts[1:] - pts[:-1], axis=1)
            if m > 2:
                b[:-2] = np.linalg.norm(pts[2:] - pts[:-2], axis=1)
            d1.append(a)
            d2.append(b)
        return np.concatenate(d1), np.concatenate(d2)

    @classmethod
    def from_polylines(cls, chains, radii, device):
        """Topology whose rest shape is the given polylines (list of (m_i, 3) arrays, m)."""
        first, last, rad = [], [], []
        off = 0
        for pts, r in zip(chains, radii):
            m = len(pts)
            first += [off] * m
            last += [off + m - 1] * m
            rad += [r] * m
            off += m
        return cls(first, last, *cls.rest_lengths(chains), rad, device)

    @classmethod
    def slots(cls, n_slots: int, capacity: int, radius: float, device):
        """``n_slots`` slots of ``capacity`` beads for fibres of different bead counts (polydisperse mats):
        slot s holds two chains, 2s (the fibre) and 2s + 1 (the unused rest of the slot, never active, at
        least one bead). :meth:`set_slot` lays a fibre of m < capacity beads into a slot in place, so the
        arrays a captured graph holds stay valid. Starts with fibres of capacity − 1 beads."""
        first, last = [], []
        for s in range(n_slots):
            a = s * capacity
            first += [a] * (capacity - 1) + [a + capacity - 1]
            last += [a + capacity - 2] * (capacity - 1) + [a + capacity - 1]
        n = n_slots * capacity
        model = cls(first, last, np.zeros(n), np.zeros(n), np.full(n, radius), device)
        model.slot_capacity = capacity
        return model

    #: beads per slot of a :meth:`slots` layout (None: one chain per slot, every chain as built)
    slot_capacity = None

    def set_slot(self, slot: int, pts: np.ndarray, radius: float):
        """Lay the fibre ``pts`` ((m, 3) m, its rest shape; m < slot_capacity) of bead radius ``radius`` (m)
        into ``slot`` of a :meth:`slots` layout: its chain's range, rest lengths and radii; the rest of the
        slot becomes the idle chain 2·slot + 1. In place (a captured graph stays valid)."""
        cap, m = self.slot_capacity, len(pts)
        if cap is None or not 1 < m < cap:
            raise ValueError(f"a slot of {cap} beads holds fibres of 2 to {cap and cap - 1} beads, got {m}")
        a = slot * cap
        first = np.r_[np.full(m, a), np.full(cap - m, a + m)].astype(np.int32)
        last = np.r_[np.full(m, a + m - 1), np.full(cap - m, a + cap - 1)].astype(np.int32)
        self.first[a:a + cap].assign(first)
        self.last[a:a + cap].assign(last)
        self.chain[a:a + cap].assign(np.r_[np.full(m, 2 * slot), np.full(cap - m, 2 * slot + 1)].astype(np.int32))
        self.radius[a:a + m].assign(np.full(m, float(radius)))
        self.starts_np[2 * slot + 1] = a + m
        self.starts.assign(self.starts_np)
        r1, r2 = self.rest_lengths([pts])
        self.rest1[a:a + cap].assign(np.r_[r1, np.zeros(cap - m)])
        self.rest2[a:a + cap].assign(np.r_[r2, np.zeros(cap - m)])

    def set_rest_shape(self, chains, chain: int = 0):
        """New rest lengths from polylines (list of (m_i, 3) arrays, m) for chains ``chain``,
        ``chain + 1``, … of the same layout, in place: arrays captured in a graph stay valid."""
        r1, r2 = self.rest_lengths(chains)
        a = int(self.starts_np[chain])
        self.rest1[a:a + len(r1)].assign(r1)
        self.rest2[a:a + len(r2)].assign(r2)


class ChainState:
    """Positions ``x`` (n, vec3d, m, unwrapped) and velocities ``v`` (n, vec3d, m/s)."""

    def __init__(self, n, device):
        wp = init_warp()
        self.x = wp.zeros(n, dtype=wp.vec3d, device=device)
        self.v = wp.zeros(n, dtype=wp.vec3d, device=device)

    def assign(self, x: np.ndarray, v: np.ndarray):
        self.x.assign(np.ascontiguousarray(x, np.float64))
        self.v.assign(np.ascontiguousarray(v, np.float64))


class _Mobile:
    """What the deposit's ``freeze`` needs: positions plus topology."""

    def __init__(self, model: ChainModel, state: ChainState):
        self.n = model.n
        self.x, self.first, self.last, self.radius = state.x, model.first, model.last, model.radius


class _BeadLists:
    """Per-bead lists of fixed capacity, ``nbr`` (n, capacity) int32 with each bead's true count in ``cnt``
    (kernels/periodic.py ``append_capped``): a build that overflowed grows the capacity to 1.5× the largest
    count and builds again; ``version`` changes with every growth (captured graphs are then re-captured)."""

    def _init_lists(self, model: ChainModel, capacity: int):
        self.cnt = self.wp.zeros(model.n, dtype=self.wp.int32, device=model.device)
        self._alloc(capacity)

    def _alloc(self, cap):
        self.capacity = cap
        self.nbr = self.wp.zeros((self.model.n, cap), dtype=self.wp.int32, device=self.model.device)
        self.version = getattr(self, "version", 0) + 1

    def _build_growing(self, launch):
        """``launch()`` (which reads ``self.nbr`` when called) until no bead's list overflowed."""
        while True:
            launch()
            most = int(self.cnt.numpy().max(initial=0))
            if most <= self.capacity:
                return
            self._alloc(int(most * 1.5) + 1)


class MobileContactList(_BeadLists):
    """Candidate mobile segments of every mobile bead (a curly fibre meeting itself, fibres in
    flight together): a Verlet list built on the device at the start of every frame
    (``kernels/mobile_list.py`` ``build_mobile_list``; ``search`` "grid" via a hash grid, "brute" the
    test oracle).

    Bead i lists segment j–j+1 of any active chain (of its own only if j ∉ [i − 3, i + 2]) if bead
    j is within ``list_radius`` = contact reach + ``margin`` (minimum image); who yields to whom
    is decided per contact (``kernels/contact.py`` ``mobile_share``). The list stays
    complete while no bead moves more than ``margin``/2 relative to the mean motion of the mobile
    beads within the frame; :meth:`check` verifies that after the frame (SimulationError, never a
    silent miss). Each entry also says which of bead i's capsules may reach the segment within the
    margin (``capsule_filter``; off: all, the reference the filter is tested against). The capacity
    per bead grows as needed (the graph is then re-captured: ``version``).
    """

    capsule_filter = True
    #: own-chain segments beyond the bonded ones left out on either side while the solver runs a frame in
    #: band mode (:meth:`rebuild` ``band=True``): the contact kernel proves them out of reach at every step
    #: instead (kernels/contact.py ``band_clear``) and a frame where one is not is run again with them
    #: listed. ~42 % of a curl's entries are these (its neighbours 3–4 bonds along); 0: never left out
    band = 2

    def __init__(self, model: ChainModel, lx, ly, reach, margin, capacity=16, search="grid"):
        wp = init_warp()
        self.wp, self.model, self.lx, self.ly = wp, model, lx, ly
        self.reach, self.margin = reach, margin
        self.max_margin = margin  # the most a frame's list may take (the domain was checked against it)
        self.list_radius = reach + margin
        if self.list_radius >= 0.5 * min(lx, ly):
            raise ValueError("mobile contact list radius must be under half the domain size")
        self.use_grid = 1 if search == "grid" else 0
        dev = model.device
        self._xw = wp.zeros(model.n, dtype=wp.vec3d, device=dev)
        self.grid = wp.HashGrid(64, 64, 16, device=dev, dtype=wp.float64)
        self._init_lists(model, capacity)
        self._x_built = None
        self.band_out = 0

    def rebuild(self, x_dev, x: np.ndarray, chain_on, margin: float | None = None, band: bool = False):
        """Build the list from the device positions ``x_dev`` ((n,) vec3d, m); ``x`` ((n, 3) m) is
        their host copy, kept for :meth:`check`; ``chain_on`` (n_chains,) int32 device array of
        active chains; ``margin`` (m) this frame's, at most the constructor's (default); ``band``: leave
        out the :attr:`band` own-chain segments (``band_out`` then says how many; 0 otherwise)."""

        wp, m = self.wp, self.model
        self.band_out = self.band if band else 0
        self.margin = self.max_margin if margin is None else min(float(margin), self.max_margin)
        self.list_radius = self.reach + self.margin
        wp.launch(wrap_points, m.n, inputs=[x_dev, self.lx, self.ly], outputs=[self._xw], device=m.device)
        if self.use_grid:
            self.grid.build(self._xw, self.list_radius)
        self._build_growing(lambda: wp.launch(
            build_mobile_list, m.n, inputs=[x_dev, self._xw, m.first, m.last, m.chain, chain_on, m.radius,
                                            self.grid.id, self.use_grid, self.list_radius,
                                            self.margin if self.capsule_filter else -1.0, m.n, self.lx, self.ly,
                                            self.band_out],
            outputs=[self.nbr, self.cnt], device=m.device))
        self._x_built = x.copy()

    def check(self, x: np.ndarray, active: np.ndarray):
        """After a frame: ``x`` ((n, 3) m) host positions, ``active`` (n,) bool beads of active
        chains. Raises SimulationError if the list built at the frame's start may have missed a contact."""
        if self._x_built is None or not active.any():
            return
        disp = (x - self._x_built)[active]
        rel = np.linalg.norm(disp - disp.mean(axis=0), axis=1).max()
        if 2.0 * rel > self.margin:
            raise StaleListError(
                f"mobile contact list went stale: a bead moved {rel * 1e6:.3g} µm relative to the fibres in "
                f"flight within one frame (allowed {0.5e6 * self.margin:.3g} µm); lower solver.check_every")


class FrozenContactList(_BeadLists):
    """The frozen elements near every mobile bead, gathered within the deposit's query radius +
    ``margin`` (m) from its hash grid (``kernels/frozen_list.py``): whole at a frame's start when the
    deposit or the chains changed (:meth:`refresh`), a row at a time in the step where it went stale. A step
    reads a bead's row instead of walking the grid while the bead and its chain neighbours stay within
    ``margin`` of where they were at the row's build (and the bead in the same periodic cell); otherwise
    the bead builds its own row again in the step and reads it (``relist``; off: it walks the grid until
    the next frame's build), and past the capacity it walks the grid as without a list. Either way it
    meets the same elements in the same order: the list changes the cost, never the result
    (tests/test_frozen_list.py). Each entry also says which of the bead's capsules may touch the
    element within the margin (``capsule_filter``; off: all, the reference the filter is tested
    against). The capacity per bead grows as needed at the frame's build (the graph is then
    re-captured: ``version``).
    """

    capsule_filter = True
    #: a bead that left its row's margin builds the row again in the step (off: it walks the grid); read when a
    #: frame's graph is captured (tools/mat_term_costs.py keeps one graph cache per setting)
    relist = True

    def __init__(self, model: ChainModel, deposit, margin: float, capacity: int = 32):
        wp = init_warp()
        self.wp, self.model, self.deposit, self.margin = wp, model, deposit, float(margin)
        self.list_radius = deposit.query_radius + self.margin
        if self.list_radius >= 0.5 * min(deposit.lx, deposit.ly):
            raise ValueError("frozen contact list radius must be under half the domain size")
        self.xb, self.xb_lo, self.xb_hi = (wp.zeros(model.n, dtype=wp.vec3d, device=model.device) for _ in range(3))
        self._launch = None  # (key, recorded launch) of the last build
        self._built = None  # what the last build was built against (:meth:`refresh`)
        self.builds = self.skipped = 0  # frames whose lists were built, and left as they were
        self._init_lists(model, capacity)

    def view(self) -> FrozenList:
        v = FrozenList()
        v.nbr, v.cnt, v.xb, v.xb_lo, v.xb_hi = self.nbr, self.cnt, self.xb, self.xb_lo, self.xb_hi
        v.margin2 = self.margin * self.margin
        v.on = 1 if self.usable else 0
        v.relist = 1 if self.relist else 0
        v.radius, v.margin = self.list_radius, self._filter_margin
        return v

    @property
    def _filter_margin(self) -> float:
        return self.margin if self.capsule_filter else -1.0

    @property
    def usable(self) -> bool:
        """Whether the entries can hold every frozen element index (int32; past it every bead walks
        the grid: the same mat, slower)."""
        return self.deposit.capacity <= MAX_ELEMENTS

    def rebuild(self, x_dev, chain_on):
        """Build the lists from the device positions ``x_dev`` ((n,) vec3d, m); ``chain_on`` (n_chains,)
        int32 device array of active chains. Grows the capacity (and builds again) if a bead's list overflowed."""
        wp, m, d = self.wp, self.model, self.deposit
        if not self.usable:
            return
        margin = self._filter_margin

        def launch():
            # recorded once per set of arrays and replayed: Warp's packing of these 18 arguments costs
            # ~150 µs a frame on a CPU, more than the kernel itself on a small mat
            key = (x_dev.ptr, chain_on.ptr, d.layout_key, d.grid.id, self.version, margin, self.list_radius)
            if self._launch is None or self._launch[0] != key:
                cmd = wp.launch(build_frozen_list, m.n,
                                inputs=[x_dev, m.first, m.last, m.radius, m.chain, chain_on, d.grid.id, d.w, d.x,
                                        d.next, d.r, self.list_radius, margin, d.lx, d.ly],
                                outputs=[self.nbr, self.cnt, self.xb, self.xb_lo, self.xb_hi], device=m.device,
                                record_cmd=True)
                self._launch = (key, cmd)
            self._launch[1].launch()

        self._build_growing(launch)
        self.builds += 1

    def _build_key(self, edits: int):
        return (self.deposit.version, self.version, self._filter_margin, self.list_radius, edits)

    def refresh(self, x_dev, chain_on, edits: int):
        """Before a frame: :meth:`rebuild` only where a valid row may lack an element, i.e. since the last
        build the deposit or the list's own arrays changed, the host set chains or their layout (``edits``,
        :attr:`ChainSolver.host_edits`: a fibre placed, a checkpoint restored), or a row rebuilt in a step
        overflowed (it then walks the grid until a build grows the list). Otherwise each row that went stale
        builds itself again in the step where it is read (``relist``): the same rows, built only where used."""
        if (not self.relist or self._built != self._build_key(edits)
                or int(self.cnt.numpy().max(initial=0)) > self.capacity):
            self.rebuild(x_dev, chain_on)
            self._built = self._build_key(edits)  # after: a build that grew the list changed its version
        else:
            self.skipped += 1


class ChainSolver:
    """Integrates the mobile chains of ``model`` against a :class:`~warpfiber.mat.deposit.Deposit`.

    Args:
        ks, kd: normalized spring (s⁻²) and damping (s⁻¹) constants; ``ks`` one number or one per
        chain (each fibre its own: :meth:`set_ks`).
        accel: (3,) body force per mass (m/s²).
        dt: time step (s). ``contact_search``: "grid" or "brute". ``friction``: Coulomb μ at contacts.
        position_friction: also enforce it at the position level (a stuck contact's tangential
        displacement of the step undone, kernels/contact.py ``capsule_contact``; the default, as
        solver.position_friction); False: on velocities only (the law before 2026-12-22).
        integrator: "symplectic" (explicit) or "implicit" (linearly implicit θ-method; ``theta`` in
        [½, 1], 1 = backward Euler). ``implicit_solver``: "sweep" or "pcr" (default: sweep on the
        CPU, pcr on a GPU; the same system, kernels/chain_pcr.py).
        mobile_contacts: the list of mobile segments near each bead (curls, fibres in flight), or None.
        frozen_contacts: the list of frozen elements near each bead (a faster way to the same contacts
        as the grid walk), or None.
    """

    def __init__(self, model: ChainModel, deposit, ks, kd, accel, dt, contact_search="grid", friction=0.5,
                 mobile_contacts: MobileContactList | None = None, integrator: str = "symplectic",
                 theta: float = 1.0, implicit_solver: str | None = None,
                 frozen_contacts: FrozenContactList | None = None, position_friction: bool = True):
        wp = init_warp()
        self.wp = wp
        self.model, self.deposit = model, deposit
        self.device = model.device
        ks_c = np.broadcast_to(np.asarray(ks, np.float64), (model.n_chains,))
        self.ks, self.kd, self.dt = float(ks_c.max()), float(kd), float(dt)
        #: (n_chains,) float64, s⁻²: each chain's κ_s
        self.ks_c = wp.array(np.ascontiguousarray(ks_c), dtype=wp.float64, device=model.device)
        # the step and the frame's inverse duration as device scalars: captured graphs read them, so
        # one graph per frame length serves every step size (the growing step, rewinds)
        self.dt_dev = self.wp.full(1, self.dt, dtype=self.wp.float64, device=self.device)
        self.inv_frame_t = self.wp.zeros(1, dtype=self.wp.float64, device=self.device)
        self.accel = wp.vec3d(*[float(a) for a in accel])
        self.friction = float(friction)
        #: μ of the position-level friction (0: off); it reads the step's start positions, copied
        #: before the contact term writes the new ones (its neighbours' must stay readable)
        self.mu_x = self.friction if position_friction else 0.0
        self.use_grid = 1 if contact_search == "grid" else 0
        #: beads a thread of the contact kernel takes: one on a GPU; all on a CPU, whose threads run one
        #: after another (the same arithmetic in the same order, without a per-bead entry cost)
        self.beads_per_thread = max(1, model.n) if wp.get_device(self.device).is_cpu else 1
        self.state = ChainState(model.n, self.device)  # result of every step
        self.stage = ChainState(model.n, self.device)  # after the chain term, before contacts
        self.x_start = wp.zeros(model.n, dtype=wp.vec3d, device=self.device) if self.mu_x > 0 else self.state.x
        if integrator not in ("symplectic", "implicit"):
            raise ValueError(f"unknown chain integrator {integrator!r}")
        self.integrator = integrator
        self.theta = float(theta)
        #: how the implicit step's system is solved: "sweep" (block LDLᵀ, one thread a chain; the
        #: CPU's) or "pcr" (parallel cyclic reduction, one thread per bead pair; a GPU's)
        self.implicit_solver = implicit_solver or ("sweep" if wp.get_device(self.device).is_cpu else "pcr")
        if integrator == "implicit" and self.implicit_solver == "sweep":  # the block-LDLᵀ factors, per bead
            self._fac = [wp.zeros(model.n, dtype=wp.mat33d, device=self.device) for _ in range(3)]
            self._fac.append(wp.zeros(model.n, dtype=wp.vec3d, device=self.device))
        elif integrator == "implicit":
            self._pcr_setup()
        #: (n_chains,) int32: 1 for chains in flight, 0 for idle slots (skipped by every term)
        self.chain_on = wp.ones(model.n_chains, dtype=wp.int32, device=self.device)
        #: counts the host's edits of which chains run and of their layout (FrozenContactList.refresh)
        self.host_edits = 0
        self._on = np.ones(model.n_chains, np.int32)
        #: (n_chains,) int32: release order of the fibre in each chain (an older one yields to a younger
        #: one only when on top of it)
        self.chain_seq = wp.array(np.arange(model.n_chains, dtype=np.int32), dtype=wp.int32, device=self.device)
        self.stats_speed = wp.zeros(model.n_chains, dtype=wp.float32, device=self.device)  # per chain
        #: (n_chains,) float32, m/s: per chain, the largest bead displacement over the last frame / its
        #: duration (the rest test's speed: blind to a per-step kick the contacts undo)
        self.stats_travel = wp.zeros(model.n_chains, dtype=wp.float32, device=self.device)
        self._x_frame0 = wp.zeros(model.n, dtype=wp.vec3d, device=self.device)  # the frame's start (rewind)
        self._v_frame0 = wp.zeros(model.n, dtype=wp.vec3d, device=self.device)
        self.stats_pen = wp.zeros(1, dtype=wp.float32, device=self.device)
        self.err = wp.zeros(1, dtype=wp.int32, device=self.device)
        #: set by the contact kernel when a segment the mobile list left out came within reach (the frame is
        #: then run again with it listed); ``band_reruns`` counts those frames
        self.band_hit = wp.zeros(1, dtype=wp.int32, device=self.device)
        self.band_reruns = 0
        # device scalars read by the captured graph: frozen count, escape height (m)
        self.n_frozen = wp.zeros(1, dtype=wp.int32, device=self.device)
        self.z_max = wp.full(1, 1.0, dtype=wp.float64, device=self.device)
        self._graphs = {}  # (steps, (deposit layout, list version)) -> captured frame
        self.steps = 0
        self.mobile_contacts = mobile_contacts
        self.frozen_contacts = frozen_contacts if self.use_grid else None  # the brute oracle takes no shortcut
        self.no_list = FrozenList()  # no list: every bead walks the grid
        self.no_list.nbr = wp.zeros((1, 1), dtype=wp.int32, device=self.device)
        self.no_list.cnt = wp.zeros(1, dtype=wp.int32, device=self.device)
        self.no_list.xb = self.no_list.xb_lo = self.no_list.xb_hi = wp.zeros(1, dtype=wp.vec3d, device=self.device)
        self.no_list.margin2, self.no_list.on, self.no_list.relist = -1.0, 0, 0
        self.no_list.radius, self.no_list.margin = 0.0, -1.0
        # an empty mobile list (none, or left out by launch_contacts): the kernel's mobile-contact loop runs zero times
        self.no_nbr = wp.zeros((model.n, 1), dtype=wp.int32, device=self.device)
        self.no_cnt = wp.zeros(model.n, dtype=wp.int32, device=self.device)
        self.no_frozen = wp.zeros(1, dtype=wp.int32, device=self.device)  # a frozen count of 0

    def set_ks(self, chain: int, ks: float):
        """κ_s (s⁻²) of ``chain`` from now on (in place: captured graphs read it)."""
        self.ks_c[chain:chain + 1].assign(np.array([ks], np.float64))

    def set_active(self, on, seq=None):
        """Which chains are in flight: (n_chains,) bools (host); idle ones are frozen in place.
        ``seq``: (n_chains,) ints, the release order of their fibres (unchanged if None)."""
        self._on = np.asarray(on, np.int32).copy()
        self.chain_on.assign(self._on)
        self.host_edits += 1
        if seq is not None:
            self.chain_seq.assign(np.asarray(seq, np.int32))

    def _pcr_layout(self):
        """Host arrays of the superblocks (bead pairs) of every chain: bead, chain start, end, index within
        the chain, count in the chain, chain. In a slot layout (:meth:`ChainModel.slots`) every slot has the
        same count, ⌈(capacity − 1)/2⌉ + 1: the fibre's ⌈m/2⌉, then the idle rest's (each on a bead of the
        rest), so a new fibre changes the contents, not the sizes."""
        st, cap = self.model.starts_np, self.model.slot_capacity
        bead, start, end, k, m, chain = [], [], [], [], [], []

        def group(c, beads, s0, s1):
            bead.extend(beads)
            start.extend([s0] * len(beads))
            end.extend([s1] * len(beads))
            k.extend(range(len(beads)))
            m.extend([len(beads)] * len(beads))
            chain.extend([c] * len(beads))

        if cap is None:
            for c in range(self.model.n_chains):
                group(c, list(range(st[c], st[c + 1], 2)), st[c], st[c + 1])
        else:
            per = cap // 2 + 1  # ⌈(cap − 1)/2⌉ + 1: the most a fibre of cap − 1 beads needs, plus one
            for slot in range(self.model.n_chains // 2):
                a, b, e = st[2 * slot], st[2 * slot + 1], st[2 * slot + 2]
                fib = list(range(a, b, 2))
                group(2 * slot, fib, a, b)
                group(2 * slot + 1, [min(b + 2 * j, e - 1) for j in range(per - len(fib))], b, e)
        return {"bead": bead, "start": start, "end": end, "k": k, "m": m, "chain": chain}

    def _pcr_setup(self):
        """Superblocks of every chain and the reduction's double buffers."""

        wp = self.wp
        lay = self._pcr_layout()
        arr = lambda a: wp.array(np.asarray(a, np.int32), dtype=wp.int32, device=self.device)  # noqa: E731
        self._sb = {key: arr(v) for key, v in lay.items()}
        self._n_sb = len(lay["bead"])
        most = max(lay["m"])
        self._pcr_levels = int(np.ceil(np.log2(most))) if most > 1 else 0
        self._pcr = [[wp.zeros(self._n_sb, dtype=Blk, device=self.device) for _ in range(3)]
                     + [wp.zeros(self._n_sb, dtype=V6, device=self.device)] for _ in range(2)]

    def layout_changed(self):
        """After :meth:`ChainModel.set_slot`: the implicit solve's superblocks of the new layout, in place."""
        self.host_edits += 1
        if self.integrator == "implicit" and self.implicit_solver == "pcr":
            for key, v in self._pcr_layout().items():
                self._sb[key].assign(np.asarray(v, np.int32))

    def _implicit_pcr(self):
        wp, m, s, t, sb = self.wp, self.model, self.state, self.stage, self._sb
        a, b = self._pcr
        wp.launch(pcr_assemble, self._n_sb,
                  inputs=[s.x, s.v, sb["bead"], sb["start"], sb["end"], sb["chain"], m.rest1, m.rest2, self.ks_c,
                          self.kd, self.accel, self.dt_dev, self.theta, self.chain_on], outputs=a, device=self.device)
        for lev in range(self._pcr_levels):
            wp.launch(pcr_level, self._n_sb, inputs=[*a, sb["k"], sb["m"], 1 << lev], outputs=b,
                      device=self.device)
            a, b = b, a
        wp.launch(pcr_finish, self._n_sb,
                  inputs=[a[0], a[3], sb["bead"], sb["end"], sb["chain"], self.chain_on, s.x, s.v, self.theta,
                          self.dt_dev], outputs=[t.x, t.v], device=self.device)

    # -- physics terms, in the order of a step -------------------------------------------------
    def chain_term(self):
        m, s, t = self.model, self.state, self.stage
        if self.integrator == "implicit" and self.implicit_solver == "pcr":
            self._implicit_pcr()
            return
        if self.integrator == "implicit":
            self.wp.launch(implicit_chains, m.n_chains,
                           inputs=[s.x, s.v, m.starts, m.rest1, m.rest2, self.ks_c, self.kd, self.accel, self.dt_dev,
                                   self.theta, *self._fac, self.chain_on], outputs=[t.x, t.v], device=self.device)
            return
        self.wp.launch(integrate_chains, m.n,
                       inputs=[s.x, s.v, m.first, m.last, m.rest1, m.rest2, self.ks_c, self.kd, self.accel, self.dt_dev,
                               m.chain, self.chain_on], outputs=[t.x, t.v], device=self.device)

    def contact_term(self):
        if self.mu_x > 0:
            self.wp.copy(self.x_start, self.state.x)
        self.launch_contacts(self.state)

    def launch_contacts(self, out, mobile: bool = True, frozen: bool = True, band: bool = True,
                        frozen_list: bool = True, stats=None):
        """``project_contacts`` from the stage into ``out`` (``.x``, ``.v``); ``x_start`` must hold the step's
        start. Leaving out the mobile list, the frozen deposit, the band check or the frozen list (every bead
        walks the grid: the same contacts), and writing the statistics to
        ``stats`` (``.pen``, ``.err``, ``.band_hit``) instead of the solver's, is for measuring what each part
        costs in place (tools/mat_term_costs.py); a step uses all of them."""
        m, t, d = self.model, self.stage, self.deposit
        mc = self.mobile_contacts
        nbr, cnt = (mc.nbr, mc.cnt) if mc is not None and mobile else (self.no_nbr, self.no_cnt)
        band_out = mc.band_out if mc is not None and band else 0
        fl = self.frozen_contacts.view() if self.frozen_contacts is not None and frozen_list else self.no_list
        dep, use_grid = (d.view(self.n_frozen), self.use_grid) if frozen else (d.view(self.no_frozen), 0)
        pen, err, hit = (self.stats_pen, self.err, self.band_hit) if stats is None else (stats.pen, stats.err,
                                                                                         stats.band_hit)
        per = self.beads_per_thread
        self.wp.launch(project_contacts, (m.n + per - 1) // per,
                       inputs=[t.x, t.v, m.first, m.last, m.radius, dep, d.spheres_view(), fl,
                               use_grid, self.z_max, self.friction, nbr, cnt, m.chain, self.chain_on,
                               self.chain_seq, self.x_start, self.mu_x, per, m.n, band_out],
                       outputs=[out.x, out.v, pen, err, hit], device=self.device)

    def step(self):
        """One time step: chain forces + integration, then non-penetration."""
        self.chain_term()
        self.contact_term()

    # -- frames ---------------------------------------------------------------------------------
    def _frame_stats(self, n):
        self.wp.launch(chain_max_speed, self.model.n, inputs=[self.state.v, self.model.chain],
                       outputs=[self.stats_speed], device=self.device)
        self.wp.launch(chain_max_travel, self.model.n,
                       inputs=[self.state.x, self._x_frame0, self.model.chain, self.inv_frame_t],
                       outputs=[self.stats_travel], device=self.device)

    def _capture(self, n):
        wp = self.wp
        load_kernels(self.device, integrate_chains, implicit_chains, project_contacts, chain_max_speed,
                     pcr_assemble)  # compile outside the capture
        with wp.ScopedCapture(device=self.device, force_module_load=False) as cap:
            wp.copy(self._x_frame0, self.state.x)
            wp.copy(self._v_frame0, self.state.v)
            for _ in range(n):
                self.step()
            self._frame_stats(n)
        return cap.graph

    def advance(self, n: int, dt: float | None = None, list_margin: float | None = None):
        """Run ``n`` steps of ``dt`` (s; default: the last one) as one replayed graph; returns (max
        speed per chain at the frame's end (n_chains,) m/s, max penetration frac); ``travel_speed``
        then holds each chain's largest bead displacement over the frame / its duration (m/s). A
        graph is kept per frame length ``n`` (the step is a device scalar). ``list_margin`` (m): the
        mobile contact list's margin for this frame (default: its largest)."""
        wp = self.wp
        if dt is not None:
            self.dt = float(dt)
        # the graph holds array pointers and the grid id, which change only when the deposit's
        # capacity grows; counts and heights are read from device scalars
        mc = self.mobile_contacts
        band = mc is not None and mc.band > 0
        if mc is not None:
            x_host = self.state.x.numpy()
            mc.rebuild(self.state.x, x_host, self.chain_on, list_margin, band=band)
        fc = self.frozen_contacts
        if fc is not None:
            fc.refresh(self.state.x, self.chain_on, self.host_edits)
        self.dt_dev.fill_(self.dt)
        self.inv_frame_t.fill_(1.0 / (n * self.dt))
        self.n_frozen.fill_(self.deposit.n)
        self._replay(n)
        if band and int(self.band_hit.numpy()[0]):
            # a segment the list left out came within reach (a hairpin): the frame again from its start,
            # with the band listed, which is what a run without the band computes for it
            self.band_reruns += 1
            self._restore_frame_start()
            mc.rebuild(self.state.x, x_host, self.chain_on, list_margin, band=False)
            self._replay(n)
        self.steps += n
        speed = self.stats_speed.numpy()
        self.travel_speed = self.stats_travel.numpy()
        pen = float(self.stats_pen.numpy()[0])
        if mc is not None:  # first: a frame that may have missed a contact is void, errors and all
            mc.check(self.state.x.numpy(), np.repeat(self._on, np.diff(self.model.starts_np)) != 0)
        err = int(self.err.numpy()[0])
        if err:
            self._raise(err, pen)
        return speed, pen

    def _replay(self, n: int):
        """One frame of ``n`` steps: zero its statistics and replay its captured graph (captured first if new:
        a graph is kept per frame length, layout of the arrays it points to, and band of the mobile list)."""
        wp, mc, fc = self.wp, self.mobile_contacts, self.frozen_contacts
        layout = (self.deposit.layout_key, mc.version if mc else 0, fc.version if fc else 0)
        key = (n, layout, mc.band_out if mc else 0)
        self.stats_speed.zero_()
        self.stats_travel.zero_()
        self.stats_pen.zero_()
        self.band_hit.zero_()
        if key not in self._graphs:
            # graphs of an older layout hold stale pointers: drop them
            self._graphs = {k: g for k, g in self._graphs.items() if k[1] == layout}
            self._graphs[key] = self._capture(n)
        wp.capture_launch(self._graphs[key])

    def rewind(self, n: int):
        """Undo the last ``advance(n)`` (after a StaleListError): positions and velocities back to
        the frame's start, its steps and error word forgotten."""
        self._restore_frame_start()
        self.steps -= n

    def _restore_frame_start(self):
        """Positions and velocities back to the last frame's start, its error word cleared."""
        self.wp.copy(self.state.x, self._x_frame0)
        self.wp.copy(self.state.v, self._v_frame0)
        self.err.zero_()

    def _raise(self, err, pen):
        why = decode(err, {
            DeviceError.NAN: "a bead position or velocity became NaN or infinite: the time step is unstable for "
                             "these constants (use the automatic step, solver.dt_s = 0)",
            DeviceError.PENETRATION: f"a bead penetrated a solid by {pen:.3g} of the contact distance in one step "
                                     "(the impact is too fast for the step, or the step is unstable for these constants)",
            DeviceError.ESCAPED: "a bead left the domain upward (a rebound, or the step is unstable for these constants)"})
        raise SimulationError("; ".join(why) + f" after {self.steps} steps at dt = {self.dt:.3g} s")

    def set_accel(self, accel):
        """The body force per mass (3,) m/s² (the field pull: (0, 0, −a) in a mat); drops the captured
        graphs, which hold the old one."""
        self.accel = self.wp.vec3d(*[float(c) for c in accel])
        self._graphs = {}

    def set_escape_height(self, z: float):
        """Height (m) above which a bead counts as escaped (error word)."""
        self.z_max.fill_(float(z))

    def mobile(self) -> _Mobile:
        return _Mobile(self.model, self.state)

