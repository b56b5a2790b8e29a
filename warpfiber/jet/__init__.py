"""The electrospinning jet from needle to collector (Reneker–Yarin bead model, PHYSICS.md §1).

- :mod:`.config` — the scene validated into frozen SI :class:`JetConfig`, and the stable step.
- :mod:`.engine` — :class:`JetBatch`: many jets integrated in one launch, frame by frame.
- :func:`run_jet` — a ``kind = "jet"`` scene to a :class:`~warpfiber.results.Result`.

Outputs: the fibre diameter and deposition speed of the leading bead when it lands (the
dissertation's definition), the time of flight, the whipping envelope (twice the largest distance
of any bead from the nozzle axis), and with ``jet.collect_ms`` > 0 the statistics of every bead that
landed in that window; ``/jet`` holds trajectory snapshots and the deposition points.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np

from ..kinds import SceneKind, register
from ..memory import jet_slot_bytes
from ..progress import Progress
from ..results import Result
from ..safety import warn
from .config import JetConfig, charge_problem, energy_speed
from .energy import EnergyAudit, energy_summary
from .engine import JetBatch, JetLog

__all__ = ["JetConfig", "JetBatch", "JetLog", "run_jet", "jet_summary", "probe_summary", "weighted_median",
           "jet_arrays", "fragment_warning"]


def jet_summary(cfg: JetConfig, lg: JetLog, n_final: int) -> dict:
    """Summary keys of one finished jet (contract: fiber_diameter_um, deposition_velocity_m_s,
    flight_time_ms, envelope_diameter_cm, n_beads) plus diagnostics."""
    f = lg.first_land
    s = {
        "fiber_diameter_um": 2e6 * f["radius"],
        # the same fibre once its solvent has left on the collector (what lies in the mat)
        "fiber_diameter_dry_um": 2e6 * float(cfg.dry_radius(f["radius"], f["cp"])),
        "polymer_fraction": f["cp"],
        "deposition_velocity_m_s": f["speed"],
        "flight_time_ms": 1e3 * f["t"],
        "envelope_diameter_cm": 2e2 * lg.envelope,
        "n_beads": int(n_final),
        "n_beads_max": int(lg.max_n),
        "n_inserted": int(lg.inserted),
        "n_refined": int(lg.refined),
        "n_dry_unsplit": int(lg.dry_unsplit),
        "n_landed": len(lg.landed_t),
        "steps": int(lg.steps),
        "coulomb_pairs": int(lg.pairs),
        "simulated_ms": 1e3 * lg.t,
        "landing_offset_cm": 1e2 * float(np.hypot(*f["x"])),
        # the fluid the jet drew from the nozzle after t = 0 over what the pump delivered in that time
        # (1 by construction with jet.feed = "pump")
        "feed_ratio": (lg.fed_volume - lg.initial_volume) / (cfg.flow_rate * lg.t) if lg.t > 0 else 0.0,
        "feed": cfg.feed,
        # is the start's charge physical (docs/jet.md, 'The charge a jet can carry'): λ₀ against the most a
        # column at the needle's potential holds, and the landing speed the field's work alone would give
        "line_charge_C_m": cfg.line_charge,
        "line_charge_bound_C_m": cfg.line_charge_bound,
        "charge_ratio": cfg.charge_ratio,
        "energy_speed_m_s": cfg.energy_speed,
        "energy_speed_dry_m_s": cfg.energy_speed_dry,
        "end_number": cfg.end_number,
        "field_number": cfg.field_number,
    }
    if lg.first_land is not None:
        s["stream_start_ms"] = 1e3 * cfg.stream_t0(lg.first_land["t"])
    # the stream: every landing, or with jet.stream_start = "steady" those from JetConfig.stream_t0 on; the
    # deposit's spread is over every landing
    win = np.ones(len(lg.landed_t), bool)
    if cfg.stream_start == "steady":
        win &= (np.array(lg.landed_t) >= cfg.stream_t0(lg.first_land["t"])) if lg.first_land is not None else False
    s["n_stream"] = int(np.sum(win))
    if len(lg.landed_t) > 1:
        s["deposit_spread_cm"] = 2e2 * float(np.hypot(*np.array(lg.landed_x).T).max())
    if s["n_stream"] > 1:
        a = np.array(lg.landed_a)[win]
        sp = np.linalg.norm(np.array(lg.landed_v)[win], axis=1)
        cp = np.array(lg.landed_cp)[win]
        s["fiber_diameter_median_um"] = 2e6 * float(np.median(a))
        a_dry = float(np.median(cfg.dry_radius(a, cp)))  # m
        s["fiber_diameter_dry_median_um"] = 2e6 * a_dry
        s["polymer_fraction_median"] = float(np.median(cp))
        s["deposition_velocity_median_m_s"] = float(np.median(sp))
        # fragments: landed beads far thinner than a steady stream of the fluid the jet took off the nozzle
        # would be, a ≪ √(Q/(π v)); a stream of them is drawn-out dry loops, not a fibre (docs/jet.md)
        q_eff = lg.fed_rate
        v_med = s["deposition_velocity_median_m_s"]
        if q_eff > 0 and v_med > 0:
            a_flux = float(np.sqrt(q_eff / (np.pi * v_med)))
            s["stream_flux_radius_um"] = 1e6 * a_flux
            s["fragment_fraction"] = float(np.mean(a < FRAGMENT_RADIUS * a_flux))
            # the landed stream's polymer flux (medians: π a_dry² v ρ_p) over what left the nozzle (Q ρ c_p0):
            # 1 for a steady stream; a window that still drains the start gives more (docs/jet.md, "Drying
            # without a switch": 1.2-1.7 in 3 ms windows of ps-cone-jet, 0.99-1.01 in 10 ms ones)
            rho_p = cfg.dry_density
            s["stream_flux_ratio"] = float(np.pi * a_dry**2 * v_med * rho_p / (q_eff * cfg.density * cfg.cp0))
        # the same by bookkeeping, free of the medians' bias: the fluid (as it left the nozzle) of the beads
        # fed after t = 0 that landed in the window, over what the nozzle gives in the window's time (1 for a
        # steady stream; the column hanging at t = 0 is left out: it holds ~10 ms of ps-cone-jet's pump)
        t_land, ids = np.array(lg.landed_t)[win], np.array(lg.landed_id)[win]
        fed = ids >= lg.n_initial
        span = float(t_land.max() - t_land.min())
        if q_eff > 0 and span > 0 and fed.any():
            s["stream_mass_ratio"] = float(np.sum(np.array(lg.landed_vol0)[win][fed]) / (q_eff * span))
    if cfg.probe_height > 0:
        s.update(probe_summary(cfg, lg))
    return s


def weighted_median(x: np.ndarray, w: np.ndarray) -> float:
    """The median of ``x`` with weights ``w`` (≥ 0, not all 0): the smallest x whose cumulative weight
    reaches half, the mean of two where it lands exactly on a boundary."""
    o = np.argsort(x)
    x, c = x[o], np.cumsum(w[o])
    half = 0.5 * c[-1]
    k = int(np.searchsorted(c, half))
    if k + 1 < len(x) and np.isclose(c[k], half, rtol=1e-12, atol=0.0):
        return float(0.5 * (x[k] + x[k + 1]))
    return float(x[k])


def probe_summary(cfg: JetConfig, lg: JetLog) -> dict:
    """The stream through the probe plane (jet.probe_height_mm above the collector) within the stream window
    (from the leading bead's landing on), over the beads fed after t = 0, each weighted by the fluid its
    segment left the nozzle with (∝ its polymer): a bead's share of the flux, whatever the beads' spacing.
    Medians by landing count beads, and where the collector lays the thread in loops or refinement splits
    segments, beads are not equal shares (docs/jet.md, "The stream above the collector")."""
    s = {"probe_height_mm": 1e3 * cfg.probe_height, "probe_crossings": len(lg.probe_t)}
    if lg.first_land is None or not lg.probe_t:
        return s
    t = np.array(lg.probe_t)
    ids = np.array(lg.probe_id)
    sel = (t >= cfg.stream_t0(lg.first_land["t"])) & (ids >= lg.n_initial)
    s["probe_stream_crossings"] = int(sel.sum())
    if sel.sum() < 2:
        return s
    w = np.array(lg.probe_vol0)[sel]
    vel = np.array(lg.probe_v)[sel]
    sp = np.linalg.norm(vel, axis=1)
    a = np.array(lg.probe_a)[sel]
    cp = np.array(lg.probe_cp)[sel]
    a_dry = np.asarray(cfg.dry_radius(a, cp))
    mean = lambda q: float(np.sum(w * q) / np.sum(w))  # noqa: E731
    s["probe_speed_m_s"] = mean(sp)
    s["probe_speed_median_m_s"] = weighted_median(sp, w)
    s["probe_normal_speed_m_s"] = mean(-vel[:, 2])  # towards the collector (the rest is the whipping's sideways)
    s["probe_diameter_um"] = 2e6 * mean(a)
    s["probe_diameter_dry_um"] = 2e6 * mean(a_dry)
    s["probe_diameter_dry_median_um"] = 2e6 * weighted_median(a_dry, w)
    s["probe_polymer_fraction"] = mean(cp)
    # the field's work on each bead's charge, over its mass now (its solvent gone, its charge kept): the most
    # kinetic energy it can carry (config.energy_speed); the share of it the stream still moves with
    e_max = 0.5 * energy_speed(cfg.charge_density, cfg.voltage, cfg.density, cfg.feed_speed, cfg.gravity,
                               cfg.distance, cp / cfg.cp0) ** 2
    s["probe_energy_speed_m_s"] = energy_speed(cfg.charge_density, cfg.voltage, cfg.density, cfg.feed_speed,
                                               cfg.gravity, cfg.distance, s["probe_polymer_fraction"] / cfg.cp0)
    s["probe_energy_fraction"] = mean(0.5 * sp**2 / e_max)
    # the fluid through the plane over what the nozzle gave in the same time (1 for a steady stream)
    q_eff = lg.fed_rate
    span = float(t[sel].max() - t[sel].min())
    if q_eff > 0 and span > 0:
        s["probe_mass_ratio"] = float(np.sum(w) / (q_eff * span))
    if span > 0:
        # the speed along the thread that carries the polymer through the plane at the stream's dry cross-section,
        # (Σ V0 / T) (ρ c_p0 / ρ_p) / (π <a_dry²>): a bead's |v| adds the loops' sideways motion, this does not
        s["probe_flux_speed_m_s"] = float(np.sum(w) / span * cfg.density * cfg.cp0 / cfg.dry_density
                                          / (np.pi * mean(a_dry**2)))
    return s


FRAGMENT_RADIUS = 0.1  # a landed bead thinner than this fraction of the stream's mass-flux radius is a fragment
FRAGMENT_WARN = 0.2  # warn when this share of the landed stream are fragments


def fragment_warning(s: dict) -> str:
    """"" or the warning a jet summary ``s`` deserves when its landed stream is mostly fragments."""
    f = s.get("fragment_fraction", 0.0)
    if f <= FRAGMENT_WARN:
        return ""
    return (f"{100 * f:.0f} % of the {s['n_landed']} landed beads are fragments (radius < {FRAGMENT_RADIUS:g} × the "
            f"mass-flux radius √(Q/(π v)) = {s['stream_flux_radius_um']:.3g} µm): dry loops were drawn out and split, "
            f"so the stream medians ({s['fiber_diameter_median_um']:.3g} µm at {s['deposition_velocity_median_m_s']:.3g}"
            " m/s) are not a fibre's; make dried threads stiffer (jet.solid_modulus_Pa) or coarsen jet.max_segment_um "
            "(docs/jet.md, 'The dissertation's trends from the bundled jets')")


def jet_arrays(lg: JetLog, probe: bool = False) -> tuple[dict, dict]:
    """``/jet/...`` datasets (snapshots as CSR over beads; deposition points; with ``probe`` the crossings of
    the probe plane) and their units."""
    snaps = lg.snaps
    offs = np.cumsum([0] + [len(s[1]) for s in snaps]).astype(np.int64)
    cat = (lambda i, w: np.concatenate([s[i] for s in snaps]) if snaps else np.zeros((0, w)))  # noqa: E731
    arrays = {
        "jet/snapshots/time_s": np.array([s[0] for s in snaps]),
        "jet/snapshots/offsets": offs,
        "jet/snapshots/position_m": cat(1, 3),
        "jet/snapshots/radius_m": cat(2, 1).reshape(-1),
        "jet/snapshots/stress_Pa": cat(3, 1).reshape(-1),
        "jet/snapshots/velocity_m_s": cat(4, 3),
        "jet/deposits/time_s": np.array(lg.landed_t),
        "jet/deposits/position_m": np.array(lg.landed_x).reshape(-1, 2),
        "jet/deposits/radius_m": np.array(lg.landed_a),
        "jet/deposits/polymer_fraction": np.array(lg.landed_cp),
        "jet/deposits/velocity_m_s": np.array(lg.landed_v).reshape(-1, 3),
        "jet/deposits/bead_id": np.array(lg.landed_id, np.int64),
    }
    units = {"jet/snapshots/offsets": "CSR into the snapshot bead arrays (snapshot k: offsets[k]:offsets[k+1]);"
                                      " bead 0 of a snapshot leads, the last is next to the nozzle",
             "jet/snapshots/stress_Pa": "Pa, the Maxwell stress of the segment above each bead",
             "jet/deposits/position_m": "m, (x, y) on the collector; the nozzle axis is x = y = 0",
             "jet/deposits/radius_m": "m, the wet jet radius at landing (mean of the bead's two segments)",
             "jet/deposits/polymer_fraction": "1, polymer weight fraction c_p at landing (the dry radius is "
                                              "radius √(c_p ρ/ρ_p))",
             "jet/deposits/bead_id": "insertion order (0 = the leading bead)"}
    if probe:
        arrays.update({
            "jet/probe/time_s": np.array(lg.probe_t),
            "jet/probe/velocity_m_s": np.array(lg.probe_v).reshape(-1, 3),
            "jet/probe/radius_m": np.array(lg.probe_a),
            "jet/probe/polymer_fraction": np.array(lg.probe_cp),
            "jet/probe/fluid_m3": np.array(lg.probe_vol0),
            "jet/probe/bead_id": np.array(lg.probe_id, np.int64),
        })
        units.update({
            "jet/probe/time_s": "s, when the bead first went below the probe plane (jet.probe_height_mm)",
            "jet/probe/radius_m": "m, the wet jet radius there (mean of the bead's two segments)",
            "jet/probe/polymer_fraction": "1, polymer weight fraction c_p there",
            "jet/probe/fluid_m3": "m³, the fluid the segment above the bead left the nozzle with (its weight in "
                                  "the probe_* means)",
            "jet/probe/bead_id": "insertion order (0 = the leading bead; ids below the start column's count are "
                                 "the column hanging at t = 0)"})
    return arrays, units


def run_jet(scene, device: str, progress: bool = False) -> Result:
    """Spin one jet for ``scene`` on ``device`` (jets are short: no checkpoints)."""
    cfg = JetConfig.from_scene(scene)
    _, problem = charge_problem(cfg.voltage, cfg.distance, cfg.nozzle_radius, cfg.charge_density, cfg.density)
    if problem:  # within the refusal limit (or jet.charge_check = "warn"): say it, run it
        warn(problem)
    t0 = time.perf_counter()
    batch = JetBatch([cfg], device)
    audit = EnergyAudit(batch) if scene["jet"]["energy_audit"] else None
    with contextlib.ExitStack() as bars:
        # the leading bead's way down, then the time left to the stream window's end (what lands after it)
        gap = bars.enter_context(Progress(100, "% of the gap", enabled=progress, desc="spinning"))
        done, window = [0, 0], []

        def tick(b):
            lg = b.logs[0]
            z = b.h["x"][0, 0, 2] if lg.first_land is None else 0.0
            pct = int(100 * (1 - z / cfg.distance))
            if pct > done[0]:
                gap.update(pct - done[0])
                done[0] = pct
            if lg.first_land is not None and cfg.collect_time > 0:
                if not window:
                    window.append(bars.enter_context(Progress(100, "%", enabled=progress,
                                                              desc="landed; to the stream window's end")))
                t1, t_end = lg.first_land["t"], cfg.stream_end(lg.first_land["t"])
                pct = min(100, int(100 * (b.t[0] - t1) / (t_end - t1)))
                if pct > done[1]:
                    window[0].update(pct - done[1])
                    done[1] = pct

        batch.run(tick)
    lg = batch.logs[0]
    summary = jet_summary(cfg, lg, int(batch.n[0]))
    frag = fragment_warning(summary)
    if frag:
        warn(frag)
    if audit is not None:
        summary.update(energy_summary(audit.report(0)))
    summary["engine_s"] = time.perf_counter() - t0
    summary["integrator"] = cfg.integrator
    arrays, units = jet_arrays(lg, probe=cfg.probe_height > 0)
    return Result(summary, scene, arrays, units)


def estimate_bytes(scene) -> tuple[int, int]:
    """(device bytes, host bytes) a jet run of ``scene`` needs: its bead slots up to ``jet.max_beads``
    (:mod:`warpfiber.memory`)."""
    j = scene["jet"]
    dev, host = jet_slot_bytes(j["viscous_bending"], j["probe_height_mm"] > 0)
    return j["max_beads"] * dev, j["max_beads"] * host


KIND = register(SceneKind("jet", run_jet, estimate_bytes, memory_key="jet.max_beads"))
