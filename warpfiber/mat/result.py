"""The result of a mat run: summary keys (contract), arrays and units, from a finished engine."""

from __future__ import annotations

import numpy as np

from ..analysis.structure import caliper_thickness, deposit_measures, svf_profile, thickness_from_heightmap
from ..results import Result
from .config import MatConfig
from .diameters import describe

INTEGRATOR = {"symplectic": "symplectic-euler + non-penetration projection",
              "implicit": "linearly-implicit-theta (θ = {theta:g}) + non-penetration projection"}


def mat_result(scene, cfg: MatConfig, eng, wall: float) -> Result:
    """The :class:`Result` of a finished :class:`~.engine.MatEngine` ``eng`` (``wall``: engine seconds)."""
    dep = eng.deposit
    h = dep.numpy()
    x, nxt, r, body = h["x"], h["next"], h["r"], h["body"]
    sp_x, sp_r = h["sp_x"], h["sp_r"]
    seg = nxt >= 0
    p0, p1 = x[seg], x[nxt[seg]]
    n_f, n_s = dep.n_bodies, dep.n_sp
    seg_len = np.linalg.norm(p1 - p0, axis=1)
    if cfg.polydisperse:  # fibres of different bead counts, each of its own diameter
        counts = np.bincount(body, minlength=n_f)
        offsets = np.r_[0, np.cumsum(counts)].astype(np.int64)
        lengths = np.bincount(body[seg], weights=seg_len, minlength=n_f)
        diam = 2.0 * r[offsets[:-1]] if n_f else np.zeros(0)
        fiber_mass = float(np.sum(cfg.density * np.pi / 4.0 * diam**2 * cfg.fiber_length))
        ks = np.asarray(cfg.fiber_ks)
    else:
        offsets = np.arange(n_f + 1, dtype=np.int64) * cfg.n_beads
        lengths = seg_len.reshape(n_f, cfg.n_segments).sum(axis=1)  # every fibre has n_segments segments
        diam = np.full(n_f, cfg.diameter)
        fiber_mass = n_f * cfg.fiber_mass
        ks = np.full(n_f, cfg.ks)
    spacer_mass = n_s * cfg.spacer_mass
    v_fib = fiber_mass / cfg.density
    v_sp = spacer_mass / cfg.spacer_density if n_s else 0.0
    # the headline thickness is the dissertation's: the top envelope a micrometer reads (the caliper,
    # Fig. 2.11's 78 µm and Eq. 2.15's τ); svf, porosity and τ are over the same box, so τ·svf = 1
    # and porosity = 1 − svf exactly. The mean top-surface height keeps its own key.
    t_mean = thickness_from_heightmap(h["hmap"])
    thickness = caliper_thickness(h["hmap"], dep.hcell, 10 * cfg.diameter)
    meas = deposit_measures(v_fib + v_sp, cfg.area, thickness, fiber_mass + spacer_mass)
    z, prof = svf_profile(p0, p1, r[seg], cfg.area, dz=0.25 * cfg.diameter, spheres=(sp_x[:, 2], sp_r))
    summary = {
        "steps": eng.solver.steps,
        "thickness_um": thickness * 1e6,
        "thickness_definition": "caliper",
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
        "thickness_caliper_um": thickness * 1e6,
        "thickness_mean_um": t_mean * 1e6,
        "svf_mean_surface": (v_fib + v_sp) / (cfg.area * t_mean) if t_mean > 0 else float("nan"),
        "thickness_max_um": float(h["hmap"].max()) * 1e6,
        "fiber_diameter_um": cfg.diameter * 1e6,
        "fiber_diameter_distribution": cfg.distribution,
        **(describe(diam, np.full(n_f, cfg.fiber_length)) if n_f and cfg.polydisperse else
           {"fiber_diameter_sd_um": 0.0, "fiber_diameter_rms_um": cfg.diameter * 1e6,
            "fiber_diameter_min_um": cfg.diameter * 1e6, "fiber_diameter_max_um": cfg.diameter * 1e6}),
        "fiber_length_um": cfg.fiber_length * 1e6,
        "fiber_length_measured_um": float(np.mean(lengths)) * 1e6 if n_f else 0.0,
        "spacer_diameter_um": cfg.spacer_diameter * 1e6,
        "spring_N_m_kg": cfg.ks,
        "spring_min_N_m_kg": float(ks.min()) if n_f else cfg.ks,
        "spring_max_N_m_kg": float(ks.max()) if n_f else cfg.ks,
        "damping_N_s_m_kg": cfg.kd,
        "dt_s": cfg.dt,
        "dt_auto": cfg.dt_auto,
        "dt_max_s": eng.dt_max,
        "integrator": INTEGRATOR[cfg.integrator].format(theta=cfg.theta),
        "fibers_in_flight": eng.slots,
        # the contact law's friction: μ, and whether it also holds positions (solver.position_friction)
        "friction": cfg.friction,
        "friction_law": "position" if cfg.position_friction else "velocity",
        # the growth cap in effect (solver.dt_growth within the explicit stability bound; 1 = a fixed step)
        "dt_growth": 2 ** cfg.dt_levels,
        "bead_steps": int(np.dot(np.asarray(eng.settle_steps, np.int64), np.asarray(eng.settle_beads, np.int64))),
        "contact_search": cfg.contact_search,
        "max_step_penetration_frac": eng.max_pen,
        "settle_steps_mean": float(np.mean(eng.settle_steps)) if eng.settle_steps else 0.0,
        "n_unsettled": eng.n_unsettled,
        "frame_rewinds": eng.n_rewinds,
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
        "fibers/diameter_m": diam,
        "profile/z_um": z * 1e6,
        "profile/svf": prof,
        "surface/height_m": h["hmap"].astype(np.float64),
        "domain/size_m": np.array([cfg.lx, cfg.ly]),
    }
    units = {"beads/body": "body index", "surface/height_m": f"m, cells of {dep.hcell:.6g} m"}
    return Result(summary, scene, arrays, units)
