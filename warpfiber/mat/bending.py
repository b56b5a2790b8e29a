"""Single-fibre three-point bending test (dissertation ch. 3.3, Figs. 3.7–3.8).

A straight fibre of diameter d spans two rigid supports a distance ``span`` apart; its mid bead is
pushed down by δ (displacement control, like an AFM tip) and the chain relaxes to equilibrium; the
force the tip then applies is F = m_bead × (reaction acceleration on the mid bead). The bead mass
is that of the fibre tube it represents, m = ρ π d²/4 · l (as in the mat).

Two facts the tool makes visible (and the docs record):
- At equilibrium the dampers carry no force, so F(δ) does not depend on κ_d and is exactly
  proportional to κ_s: the slope's inverse is κ_s = κ_s,ref · s_target / s_ref at the same δ.
  (The dissertation's Fig. 3.8 finds κ_d-dependent matches: its slope was not read at rest.)
- A straight chain of 1st- and 2nd-neighbour springs has no linear bending stiffness: F ∝ δ³ for
  small δ (the springs only stretch to second order), so the "slope" F/δ grows with δ and must be
  quoted at a deflection.

Supports: ``"clamped"`` holds the two end beads and their neighbours (no rotation at the supports,
"fixed between two rigid supports"); ``"pinned"`` holds only the end beads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..device import init_warp, load_kernels
from ..errors import BadInputError, SimulationError
from .config import stable_dt
from .solver import ChainModel, ChainState
from ..kernels.bending import hold_pinned, max_free_speed, reaction_accel
from ..kernels.chain import integrate_chains


@dataclass(frozen=True)
class BendingResult:
    """Equilibrium of one prescribed deflection. SI: δ m, F N, slope N/m."""

    deflection: float
    force: float
    steps: int
    residual_speed: float

    @property
    def slope(self) -> float:
        return self.force / self.deflection


class BendingTest:
    """Displacement-controlled three-point bending of one bead chain.

    Args:
        diameter: m. span: m, support to support. ks: s⁻². kd: s⁻¹. density: kg/m³.
        supports: "clamped" or "pinned". dt: s (0: the automatic stable step of the chain).
    """

    def __init__(self, diameter, span, ks, kd, density, supports="clamped", dt=0.0, device="cpu"):
        if supports not in ("clamped", "pinned"):
            raise BadInputError(f'supports must be "clamped" or "pinned", got {supports!r}')
        if not (diameter > 0 and span > 4 * diameter and ks > 0 and kd >= 0 and density > 0):
            raise BadInputError("need diameter > 0, span > 4 diameters, ks > 0, kd >= 0, density > 0")
        wp = init_warp()
        self.wp, self.device = wp, device
        n_seg = 2 * max(2, round(span / diameter / 2))  # even: there is a mid bead
        self.n_seg, self.mid = n_seg, n_seg // 2
        self.spacing = span / n_seg
        self.mass = density * math.pi * diameter ** 2 / 4 * self.spacing
        self.ks, self.kd = float(ks), float(kd)
        self.dt = float(dt) or stable_dt(ks, kd)
        self.dt_dev = wp.full(1, self.dt, dtype=wp.float64, device=device)  # read by the chain kernel
        self.ks_dev = wp.full(1, self.ks, dtype=wp.float64, device=device)  # κ_s of the one chain
        self.x0 = np.zeros((n_seg + 1, 3))
        self.x0[:, 0] = np.arange(n_seg + 1) * self.spacing
        held = [0, n_seg] + ([1, n_seg - 1] if supports == "clamped" else []) + [self.mid]
        pinned = np.zeros(n_seg + 1, np.int32)
        pinned[held] = 1
        self.model = ChainModel.from_polylines([self.x0], [diameter / 2], device)
        self.state, self.stage = ChainState(self.model.n, device), ChainState(self.model.n, device)
        self.pinned = wp.array(pinned, dtype=wp.int32, device=device)
        self.x_pin = wp.zeros(self.model.n, dtype=wp.vec3d, device=device)
        self.speed = wp.zeros(1, dtype=wp.float32, device=device)
        self.reac = wp.zeros(1, dtype=wp.vec3d, device=device)
        self._on = wp.ones(1, dtype=wp.int32, device=device)  # the one chain is always active
        self._graph = None

    def _chunk(self, n):
        wp, m, s, t = self.wp, self.model, self.state, self.stage
        zero = wp.vec3d(0.0, 0.0, 0.0)
        for _ in range(n // 2):  # ping-pong between the two states: no copies
            for a, b in ((s, t), (t, s)):
                wp.launch(integrate_chains, m.n, inputs=[a.x, a.v, m.first, m.last, m.rest1, m.rest2,
                                                           self.ks_dev, self.kd, zero, self.dt_dev, m.chain,
                                                           self._on],
                          outputs=[b.x, b.v], device=self.device)
                wp.launch(hold_pinned, m.n, inputs=[self.pinned, self.x_pin], outputs=[b.x, b.v],
                          device=self.device)
        wp.launch(max_free_speed, m.n, inputs=[self.pinned, s.v], outputs=[self.speed], device=self.device)

    def deflect(self, delta: float, rtol: float = 1e-7, max_steps: int = 5_000_000, chunk: int = 2000,
                start=None) -> BendingResult:
        """Push the mid bead down by ``delta`` (m) and relax to rest; returns the tip force.

        Rest: the tip force changes by less than ``rtol`` relative over a chunk of steps. ``start``
        ((n, 3) m) is an initial shape (e.g. the previous, smaller deflection's) to relax from.
        """

        wp = self.wp
        x = (self.x0 if start is None else start).copy()
        if start is None:  # a triangle through the new tip position relaxes faster than a line
            s = self.x0[:, 0] / self.x0[-1, 0]
            x[:, 2] = -delta * (1.0 - np.abs(2.0 * s - 1.0))
        x[self.mid, 2] = -delta
        pin = self.x0.copy()
        pin[self.mid, 2] = -delta
        self.x_pin.assign(pin)
        self.state.assign(x, np.zeros_like(x))
        if self._graph is None:  # compile outside the capture
            load_kernels(self.device, integrate_chains, hold_pinned, reaction_accel, max_free_speed)
            with wp.ScopedCapture(device=self.device, force_module_load=False) as cap:
                self._chunk(chunk)
            self._graph = cap.graph
        steps, f_old = 0, None
        while steps < max_steps:
            self.speed.zero_()
            wp.capture_launch(self._graph)
            steps += chunk
            if not np.all(np.isfinite(self.state.x.numpy())):
                raise SimulationError(f"bending test became NaN at dt = {self.dt:.3g} s")
            f = self.force()
            if f_old is not None and abs(f - f_old) <= rtol * abs(f):
                return BendingResult(delta, f, steps, float(self.speed.numpy()[0]))
            f_old = f
        raise SimulationError(f"bending test did not come to rest in {max_steps} steps (δ = {delta:.3g} m)")

    def force(self) -> float:
        """N: downward force the tip applies to hold the mid bead where it is."""

        m, s = self.model, self.state
        self.wp.launch(reaction_accel, 1, inputs=[self.mid, s.x, s.v, m.first, m.last, m.rest1, m.rest2,
                                                     self.ks, self.kd], outputs=[self.reac], device=self.device)
        return float(self.reac.numpy()[0][2]) * self.mass  # chain pulls the tip up (+z): tip pushes down

    def shape(self) -> np.ndarray:
        return self.state.x.numpy().copy()

    def curve(self, deflections) -> list[BendingResult]:
        """Equilibrium forces at increasing ``deflections`` (m), each relaxed from the last shape."""
        out, prev = [], None
        for d in sorted(deflections):
            r = self.deflect(d, start=None if prev is None else _scaled(prev, d))
            out.append(r)
            prev = (self.shape(), d)
        return out


def _scaled(prev, d):
    x, d0 = prev
    x = x.copy()
    x[:, 2] *= d / d0
    return x


def calibrate_ks(target_slope: float, deflection: float, **kw) -> tuple[float, BendingResult]:
    """κ_s (s⁻²) whose secant slope F/δ at ``deflection`` (m) is ``target_slope`` (N/m).

    Exact by linearity: at rest every force is κ_s m × geometry, so one run at a reference κ_s
    suffices. ``kw`` are :class:`BendingTest` arguments (``ks`` is the reference).
    """
    t = BendingTest(**kw)
    r = t.deflect(deflection)
    return t.ks * target_slope / r.slope, r
