"""Coulomb friction at a resting contact, against closed forms (kernels/contact.py ``capsule_contact``
and the substrate).

A short straight fibre rests on the substrate, or along the top of a frozen fibre, under a pull tilted
by φ from the vertical. Coulomb: it sticks while tan φ < μ; past that it slides with acceleration
a (sin φ − μ cos φ). With friction enforced on velocities only, a stuck contact still creeps by what
the integrated pull moved it before the projection, a sin φ h² per explicit step (a drift speed
a sin φ h: a numerical artefact that grows with the step); with ``solver.position_friction`` it does
not move at all.
"""

import math

import numpy as np
import pytest

import warpfiber as wf
from conftest import SMALL_MAT
from warpfiber.mat import MatEngine
from warpfiber.mat.config import MatConfig


def _engine(position_friction):
    sc = wf.Scene.from_toml(SMALL_MAT).with_overrides({"fibers.friction": 0.5, "fibers.spring_N_m_kg": 1e12,
                                                       "solver.integrator": "symplectic",
                                                       "solver.dt_growth": 1,
                                                       "solver.position_friction": position_friction})
    return MatEngine(MatConfig.from_scene(sc), "cpu")


def _line(cfg, start, direction):
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    s = np.arange(cfg.n_beads) * cfg.bead_spacing
    return np.asarray(start, float)[None, :] + s[:, None] * u[None, :]


def _rest_then_watch(eng, tan_phi, on_fibre, settle=4000, watch=4000):
    """Tilt the pull to tan φ (along x), drop a fibre lying along x onto the substrate (or along the
    top of a frozen fibre), let it land for ``settle`` steps, then watch ``watch`` steps. Returns the
    mean x displacement (m), the mean x velocity at the watch's start and end (m/s), and h (s)."""
    cfg, sv = eng.cfg, eng.solver
    if on_fibre:  # a frozen support fibre along x, the test fibre placed exactly on top of it
        eng.deposit_fiber(_line(cfg, (10e-6, 30e-6, 0), (1, 0, 0)))
    phi = math.atan(tan_phi)
    a = cfg.field_accel
    sv.set_accel((a * math.sin(phi), 0.0, -a * math.cos(phi)))
    n = len(_line(cfg, (0, 0, 0), (1, 0, 0)))
    eng.place(0, _line(cfg, (10e-6, 30e-6, 0), (1, 0, 0)))
    sv.advance(settle, cfg.dt)
    x1 = sv.state.x.numpy()[:n].copy()
    v1 = sv.state.v.numpy()[:n, 0].mean()
    sv.advance(watch, cfg.dt)
    x2 = sv.state.x.numpy()[:n]
    v2 = sv.state.v.numpy()[:n, 0].mean()
    return float((x2 - x1)[:, 0].mean()), float(v1), float(v2), cfg.dt, a, phi


@pytest.mark.parametrize("on_fibre", [False, True], ids=["substrate", "frozen-fibre"])
def test_a_stuck_contact_does_not_creep_with_position_friction(on_fibre):
    drift, _, _, h, a, phi = _rest_then_watch(_engine(True), 0.2, on_fibre)
    creep = a * math.sin(phi) * h * h * 4000  # what velocity-only friction lets it creep (below)
    assert abs(drift) < 1e-6 * creep


@pytest.mark.parametrize("on_fibre", [False, True], ids=["substrate", "frozen-fibre"])
def test_velocity_only_friction_creeps_by_the_integrated_pull(on_fibre):
    drift, v1, v2, h, a, phi = _rest_then_watch(_engine(False), 0.2, on_fibre)
    creep_speed = a * math.sin(phi) * h
    assert abs(v1) < 1e-3 * creep_speed and abs(v2) < 1e-3 * creep_speed  # its velocity says "stuck" ...
    assert drift == pytest.approx(a * math.sin(phi) * h * h * 4000, rel=0.02)  # ... its position creeps


@pytest.mark.parametrize("position_friction", [True, False])
def test_past_the_friction_angle_it_slides_at_the_coulomb_rate(position_friction):
    _, v1, v2, h, a, phi = _rest_then_watch(_engine(position_friction), 1.0, False)
    rate = (v2 - v1) / (4000 * h)
    assert rate == pytest.approx(a * (math.sin(phi) - 0.5 * math.cos(phi)), rel=0.01)


def test_the_summary_names_the_friction_law_that_made_the_mat():
    """A mat's summary says which law held its contacts (results must be reproducible from it); the two
    laws give different mats, so the key names something that matters."""
    base = wf.Scene.from_toml(SMALL_MAT).with_overrides({"fibers.basis_weight_gsm": 1.0})
    cfg = MatConfig.from_scene(base)
    got = {}
    for on in (True, False):
        r = wf.run(base.with_overrides({"solver.position_friction": on}), device="cpu")
        s = r.summary
        assert s["friction_law"] == ("position" if on else "velocity")
        assert s["friction"] == cfg.friction and s["dt_growth"] == 2 ** cfg.dt_levels
        got[on] = r["beads/position_m"]
    assert got[True].shape != got[False].shape or not np.array_equal(got[True], got[False])
