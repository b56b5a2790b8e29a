"""The energy budget of a jet: where the kinetic energy it lands with comes from (SI units, J).

A jet's mechanical energy E = K + U_e + U_s + U_g is its kinetic energy K = Σ ½ m v² (moving beads); its
electrostatic energy U_e = Σ q (½ φ_c + φ_n + φ_a) over the charged beads (the other beads' softened Coulomb
potential φ_c, the nozzle charge's φ_n and the applied field's φ_a, kernels/jet.py ``potentials``: the
potentials whose gradients ``rates`` takes as forces) plus the nozzle charge's q_noz V₀; the Maxwell springs'
stored energy U_s = Σ σ² V / (2 G) (the segments with a moving end); and gravity's U_g = Σ m g z. The surface
energy U_γ = Σ 2 α √(π V l) is reported beside it, not in E: the bead model's surface tension is the curvature
force only (no axial part), not the gradient of U_γ — unless ``jet.capillary = "surface-energy"``, whose force is
−∇U_γ: then U_γ is in E, and what the fluid's volume changes (the pump's, evaporation's) bring to it is ``surface``.

:class:`EnergyAudit` follows a :class:`~warpfiber.jet.engine.JetBatch` frame by frame and books every
change of E to one term:

- ``dynamics``: over the device steps at the frame's start parameters (charges, masses, moduli, softening),
  E(x₁, v₁; p₀) − E(x₀, v₀; p₀) plus the kinetic energy of the beads that landed (booked to ``landed_kinetic``),
  less the pump's work. Without dissipation this is zero to the integrator's error; the Maxwell dissipation
  Σ σ² V/(G θ), the bending's and the air's losses and the surface tension's work are in it.
- ``pump``: the pump's work −σ Q dt on the top segment, summed every step on the device (kernels/jet.py ``pump``):
  it pushes fresh fluid in against the top segment's pressure −σ.
- ``landing``: what E loses when the beads that landed stop (at x₁): their charge goes to the collector, and
  the springs between two landed beads no longer act on anything. Their kinetic energy is ``landed_kinetic``.
- ``supply``: the rest of E(x₁, v₁; p₁) − E(x₁, v₁; p₀) in U_e: the pump's fresh charge entering the top
  segment and the nozzle charge (which sits at the needle's potential V₀, so each coulomb the supply
  delivers brings V₀ plus the jet's own potential there: the field's work ρ_q V₀/ρ per kg is in here).
- ``mass``: the same in K and U_g (evaporation takes mass, and its kinetic energy, away).
- ``stress``: the same in U_s (drying stiffens G, the pump dilutes σ).
- ``surface``: the same in U_γ, with ``capillary = "surface-energy"`` (the pumped volume's new surface, evaporation's
  lost surface; zero otherwise).
- ``insertion``, ``refinement``, ``host``: E after the host's terms minus E before, in frames that inserted
  a bead, split a segment (and inserted none), or neither.

The terms sum to E(now) − E(start) + the landed kinetic energy, exactly (each is a difference of the same
evaluations). The booking is first order in a frame's change of the parameters (at most 256 steps,
:meth:`JetBatch._choose_steps`). Cost: three or four Coulomb sums a frame on the batch's device.
"""

from __future__ import annotations

import math

import numpy as np

from .engine import HELD_STATE

TERMS = ("dynamics", "pump", "supply", "landing", "mass", "stress", "surface", "insertion", "refinement", "host")


def _params_of(b, j: int, n: int) -> dict:
    """Copies (host) of jet j's parameter arrays, its first n beads: what the device steps hold fixed
    but for the slow changes the audit books separately."""
    d = b.d
    out = {k: d[k].numpy()[j, :n].copy() for k in ("m", "q", "soft")}
    out.update({k: b.h[k][j, :n].copy() for k in ("vol", "G", "frozen")})
    out["q_noz"] = float(d["q_noz"].numpy()[j])
    return out


def jet_energy(b, j: int, x: np.ndarray, v: np.ndarray, sig: np.ndarray, p: dict) -> dict:
    """The energies (J) of jet j of batch ``b`` at positions ``x`` (n, 3) m, velocities ``v`` (n, 3) m/s,
    stresses ``sig`` (n,) Pa with parameters ``p`` (:func:`_params_of`): K, U_e (and its parts U_coulomb,
    U_nozzle, U_field), U_s, U_g, U_surface and U_surface_in_E (all of it with ``capillary = "surface-energy"``,
    else 0), E = K + U_e + U_s + U_g + U_surface_in_E."""
    from ..kernels.jet import potentials

    wp, cfg = b.wp, b.cfgs[j]
    n = len(x)
    dev = b.device
    f64 = lambda a: wp.array(np.ascontiguousarray(a, dtype=np.float64)[None, :], dtype=wp.float64, device=dev)  # noqa: E731
    out = [wp.zeros((1, n), dtype=wp.float64, device=dev) for _ in range(3)]
    wp.launch(potentials, (1, n), inputs=[
        wp.array(np.ascontiguousarray(x)[None], dtype=wp.vec3d, device=dev), wp.array(np.array([n], np.int32), device=dev),
        b.params[j:j + 1], f64(p["q"]), wp.array(np.ascontiguousarray(p["frozen"], dtype=np.int32)[None], device=dev),
        f64(p["soft"]), wp.array(np.array([p["q_noz"]]), dtype=wp.float64, device=dev)], outputs=out, device=dev)
    phi_c, phi_n, phi_a = (o.numpy()[0] for o in out)
    charged = (p["frozen"] == 0) | (p["frozen"] == HELD_STATE)  # free or held
    q = np.where(charged, p["q"], 0.0)
    moving = p["frozen"] == 0
    m = np.where(moving, p["m"], 0.0)
    top = np.vstack([x[1:], b.nozzle[j][None]])
    l = np.linalg.norm(top - x, axis=1)
    e = {"K": float(0.5 * np.sum(m * np.einsum("ij,ij->i", v, v))),
         "U_coulomb": float(0.5 * np.sum(q * phi_c)), "U_nozzle": float(np.sum(q * phi_n)),
         # the nozzle charge sits at the needle's potential V₀: the supply's charge enters there
         "U_field": float(np.sum(q * phi_a) + p["q_noz"] * cfg.voltage),
         # the springs that still act on a moving bead (one between two landed beads holds nothing)
         "U_s": float(np.sum(np.where(moving | np.append(moving[1:], False), sig**2 * p["vol"] / (2.0 * p["G"]), 0.0))),
         "U_g": float(cfg.gravity * np.sum(m * x[:, 2])),
         "U_surface": float(cfg.surface_tension * np.sum(2.0 * np.sqrt(math.pi * p["vol"] * l)))}
    e["U_e"] = e["U_coulomb"] + e["U_nozzle"] + e["U_field"]
    # the part of U_γ in E: all of it where the force is −∇U_γ, none for Reneker's curvature force
    e["U_surface_in_E"] = e["U_surface"] if cfg.capillary == "surface-energy" else 0.0
    e["E"] = e["K"] + e["U_e"] + e["U_s"] + e["U_g"] + e["U_surface_in_E"]
    return e


class EnergyAudit:
    """The energy budget of every jet of a batch, frame by frame (see the module's docstring). Attach it
    once the batch is built (``EnergyAudit(batch)``, it adds itself to ``batch.observers``); read
    ``totals[j]`` (J, each of :data:`TERMS` plus ``landed_kinetic``, ``landed_mass`` (kg),
    ``dissipated_estimate``) and ``E0[j]``, ``now[j]`` (the energies at the start and after the last frame),
    or :meth:`report`."""

    def __init__(self, batch):
        self.b = batch
        J = batch.J
        self.totals = [dict.fromkeys(TERMS + ("landed_kinetic", "landed_mass", "dissipated_estimate"), 0.0)
                       for _ in range(J)]
        self.frames = [0] * J
        self._start = [None] * J  # (x, v, sig, params, t, D) at each jet's frame start
        self._mid = [None] * J
        self._pump = [float(w) for w in batch.d["pump_work"].numpy()]  # J, the pump's work so far
        self.E0 = [None] * J
        self.now = [None] * J
        for j in range(J):
            self._begin(j)
            self.E0[j] = dict(self.now[j])
        batch.observers.append(self)

    def _state(self, j):
        n = int(self.b.n[j])
        h = self.b.h
        return h["x"][j, :n].copy(), h["v"][j, :n].copy(), h["sig"][j, :n].copy()

    def _dissipation(self, j, sig, p) -> float:
        """W: Σ σ² V / (G θ) of the Maxwell dashpots (their viscosity μ = G θ)."""
        n = len(sig)
        return float(np.sum(sig**2 * p["vol"] / (p["G"] * self.b.h["theta"][j, :n])))

    def _begin(self, j):
        x, v, sig = self._state(j)
        p = _params_of(self.b, j, len(x))
        self.now[j] = jet_energy(self.b, j, x, v, sig, p)
        self._start[j] = (x, v, sig, p, float(self.b.t[j]), self._dissipation(j, sig, p))

    def before_host(self, b, jets):
        """After the device steps of a frame, before the host's terms (JetBatch.frame calls it)."""
        for j in jets:
            x0, v0, s0, p0, t0, d0 = self._start[j]
            x1, v1, s1 = self._state(j)
            n0, n1 = len(x0), len(x1)
            if n1 != n0:  # (the device never changes the bead count)
                raise RuntimeError("EnergyAudit: the bead count changed on the device")
            tot = self.totals[j]
            landed = (p0["frozen"] == 0) & (b.h["frozen"][j, :n1] != 0) & (b.h["frozen"][j, :n1] != HELD_STATE)
            lv = b.h["land_v"][j, :n1][landed]
            landed_k = float(0.5 * np.sum(p0["m"][landed] * np.einsum("ij,ij->i", lv, lv)))
            tot["landed_kinetic"] += landed_k
            tot["landed_mass"] += float(np.sum(p0["m"][landed]))
            e_p0 = jet_energy(b, j, x1, v1, s1, p0)
            # a landed bead's kinetic energy went to the collector (landed_kinetic), not to the dynamics; the
            # pump's work on the top segment (kernels/jet.py pump, summed each step) is the pump's
            pw = float(b.d["pump_work"].numpy()[j])
            tot["pump"] += pw - self._pump[j]
            tot["dynamics"] += e_p0["E"] - self.now[j]["E"] + landed_k - (pw - self._pump[j])
            self._pump[j] = pw
            p1 = _params_of(b, j, n1)
            e1 = jet_energy(b, j, x1, v1, s1, p1)
            e_g = e_p0
            if landed.any():  # the landed beads' charge, and the springs they stopped, went to the collector
                e_g = jet_energy(b, j, x1, v1, s1, {**p0, "q": np.where(landed, 0.0, p0["q"]),
                                                   "frozen": np.where(landed, 1, p0["frozen"])})
            tot["landing"] += e_g["E"] - e_p0["E"]
            tot["supply"] += e1["U_e"] - e_g["U_e"]
            tot["mass"] += (e1["K"] + e1["U_g"]) - (e_g["K"] + e_g["U_g"])
            tot["stress"] += e1["U_s"] - e_g["U_s"]
            tot["surface"] += e1["U_surface_in_E"] - e_g["U_surface_in_E"]
            tot["dissipated_estimate"] += 0.5 * (d0 + self._dissipation(j, s1, p1)) * (float(b.t[j]) - t0)
            lg = b.logs[j]
            self._mid[j] = (e1, lg.inserted, lg.refined)

    def after_host(self, b, jets):
        """After the host's terms and the upload (JetBatch.frame calls it): the events' jumps, the next start."""
        for j in jets:
            e1, ins, ref = self._mid[j]
            self._begin(j)
            lg, tot = b.logs[j], self.totals[j]
            kind = "insertion" if lg.inserted != ins else ("refinement" if lg.refined != ref else "host")
            tot[kind] += self.now[j]["E"] - e1["E"]
            self.frames[j] += 1

    def report(self, j: int = 0) -> dict:
        """Jet j's budget (J), with its closure: ``residual`` = E(now) − E(start) + landed kinetic − Σ terms
        (round-off only), the mass fed after t = 0 (kg; the start column's energy is in E_start) and the
        specific energies (J/kg) of the supply per kg fed, of what landed and of the field's work ρ_q V₀/ρ."""
        tot = dict(self.totals[j])
        booked = sum(tot[k] for k in TERMS)
        cfg = self.b.cfgs[j]
        out = {**tot, "E_start": self.E0[j]["E"], "E_now": self.now[j]["E"],
               "residual": self.now[j]["E"] - self.E0[j]["E"] + tot["landed_kinetic"] - booked,
               "frames": self.frames[j], "now": dict(self.now[j]),
               "field_work_J_kg": cfg.charge_density * cfg.voltage / cfg.density}
        lg = self.b.logs[j]
        out["fed_mass"] = cfg.density * (lg.fed_volume - lg.initial_volume)  # kg of solution fed after t = 0
        out["supply_J_kg_fed"] = tot["supply"] / out["fed_mass"] if out["fed_mass"] > 0 else 0.0
        if tot["landed_mass"] > 0:
            out["landed_kinetic_J_kg"] = tot["landed_kinetic"] / tot["landed_mass"]
            out["landed_speed_rms_m_s"] = math.sqrt(2.0 * out["landed_kinetic_J_kg"])
        return out


def energy_summary(rep: dict) -> dict:
    """Summary keys (``energy_*``) of :meth:`EnergyAudit.report`: each term and the landed kinetic energy (J),
    the supply per kg fed after t = 0 beside the field's work ρ_q V₀/ρ (J/kg), the landed rms speed (m/s)."""
    out = {f"energy_{k}_J": float(rep[k]) for k in TERMS + ("landed_kinetic", "dissipated_estimate", "residual")}
    out.update({"energy_start_J": rep["E_start"], "energy_end_J": rep["E_now"],
                "energy_supply_J_kg": rep["supply_J_kg_fed"], "energy_field_work_J_kg": rep["field_work_J_kg"]})
    if "landed_speed_rms_m_s" in rep:
        out["energy_landed_speed_rms_m_s"] = rep["landed_speed_rms_m_s"]
    return out
