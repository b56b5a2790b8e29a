"""The electrospinning jet: closed forms, conservation, the Coulomb sum against brute force, and
the bundled jets (PHYSICS.md §1)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import warpfiber as wf
from conftest import needs_cuda
from warpfiber.jet import JetBatch, JetConfig, jet_summary
from warpfiber.kernels.jet import JetParams, clock, curvature_vector, evaporate, maxwell_exact, needle_field, pump

EPS0 = 8.8541878128e-12


def base_cfg(**kw):
    """A bare jet: no surface tension, evaporation, perturbation, softening, insertion or refinement."""
    c = dict(voltage=1e3, distance=1.0, flow_rate=0.0, nozzle_radius=1e-4, cp0=0.2, density=1000.0,
             charge_density=100.0, viscosity=6.0, relaxation_time=1e-3, surface_tension=0.0,
             perturbation_frequency=0.0, perturbation_amplitude=0.0, gravity=0.0, evaporation=False,
             vapor_diffusivity=1e-5, vapor_excess=3e-4, air_nu=1.5e-5, air_density=0.0, viscosity_B=7.0,
             viscosity_m=0.1, solid_fraction=0.9, insert_length=1e-3, max_segment=math.inf, coulomb_softening=0.0,
             collect_time=0.0, max_time=1.0, max_beads=1000, snapshot_interval=0.0, insertion=False)
    c.update(kw)
    return JetConfig(**c)


def dumbbell_cfg(**kw):
    """SI values whose dimensionless groups (Reneker 2000) are Q = F_ve = 12, V = 2, with L = 1 mm
    and θ = 1 ms: one bead below a fixed charged nozzle bead (both carry half the segment's charge)."""
    L, th, rho, a0 = 1e-3, 1e-3, 1000.0, 1e-4
    G = 12 * rho * L**2 / (2 * th**2)  # F_ve = 2 G θ² / (ρ L²)
    V = math.pi * a0**2 * L
    rq = math.sqrt(12 * 8 * math.pi * EPS0 * rho * L**3 / (V * th**2))  # Q = ρ_q² V θ² / (8π ε₀ ρ L³)
    E = 2 * rho * L / th**2 / rq  # V = ρ_q E θ² / (ρ L)
    return base_cfg(voltage=E, distance=1.0, nozzle_radius=a0, density=rho, charge_density=rq,
                    viscosity=G * th, relaxation_time=th, insert_length=L, **kw), L, G


def run_fixed(b, dt, t_end, chunk=1000):
    b.dt[:] = dt
    b.d["dt"].assign(b.dt)
    n = int(round(t_end / dt))
    g = b.graph(min(chunk, n))
    for _ in range(n // min(chunk, n)):
        b.wp.capture_launch(g)


@pytest.mark.parametrize("integrator,dt,tol", [("rk4", 1e-6, 2e-6), ("symplectic", 1e-7, 2e-4)])
def test_dimensionless_dumbbell(integrator, dt, tol):
    """l and σ at t/θ = 1, 2, 5, 10 against the values in PHYSICS.md (dl/dt = v,
    dv/dt = V + Q/l² − F_ve σ/l, dσ/dt = v/l − σ from l = 1, v = σ = 0)."""
    cfg, L, G = dumbbell_cfg(integrator=integrator)
    ref = {1: (3.891967, 0.832576), 2: (7.697784, 0.720041), 5: (26.98853, 0.393812), 10: (95.85942, 0.215502)}
    b = JetBatch([cfg], "cpu")
    t = 0
    for T, (l_ref, s_ref) in ref.items():
        run_fixed(b, dt, (T - t) * 1e-3)
        t = T
        l = (1.0 - b.d["x"].numpy()[0, 0, 2]) / L
        s = b.d["sig"].numpy()[0, 0] / G
        assert l == pytest.approx(l_ref, rel=tol)
        assert s == pytest.approx(s_ref, rel=tol, abs=tol)


def test_symplectic_dumbbell_converges_first_order():
    cfg, L, G = dumbbell_cfg(integrator="symplectic")
    err = []
    for dt in (4e-6, 1e-6):
        b = JetBatch([cfg], "cpu")
        run_fixed(b, dt, 2e-3)
        err.append(abs((1.0 - b.d["x"].numpy()[0, 0, 2]) / L - 7.697784))
    assert 2.5 < err[0] / err[1] < 6.0  # ~4 for a first-order scheme at 4x smaller dt


def test_maxwell_relaxation_closed_form():
    """A segment held at fixed length (its bead landed: frozen) relaxes as σ₀ e^{−t/θ}."""
    for integ in ("rk4", "symplectic"):
        cfg = base_cfg(integrator=integ)
        b = JetBatch([cfg], "cpu")
        b.h["frozen"][0, 0] = 2
        b.h["sig"][0, 0] = 1e4
        b.upload()
        run_fixed(b, 2e-5, 2e-3, chunk=100)
        assert b.d["sig"].numpy()[0, 0] == pytest.approx(1e4 * math.exp(-2.0), rel=1e-6)


def test_maxwell_step_response_exact(wp):
    """Stretching at a constant rate ε̇ (l = l₀ e^{ε̇t}) from rest: σ = G θ ε̇ (1 − e^{−t/θ}); the
    symplectic path's exact update reproduces it to round-off at any step."""

    cfg = base_cfg()
    b = JetBatch([cfg], "cpu")
    G, th, rate, h = cfg.modulus, cfg.relaxation_time, 50.0, 1e-4
    noz = np.array([0.0, 0.0, 1.0])
    l0 = 1e-3
    x_old = wp.zeros((1, b.C), dtype=wp.vec3d)
    x_new = wp.zeros((1, b.C), dtype=wp.vec3d)
    b.d["dt"].assign(np.array([h]))
    for k in range(30):
        x_old.assign(np.tile(noz - [0, 0, l0 * math.exp(rate * k * h)], (1, b.C, 1)))
        x_new.assign(np.tile(noz - [0, 0, l0 * math.exp(rate * (k + 1) * h)], (1, b.C, 1)))
        wp.launch(maxwell_exact, (1, b.C), inputs=[b.d["dt"], b.d["n"], b.params, x_old, x_new, b.d["G"],
                                                     b.d["theta"], b.d["vol"]], outputs=[b.d["sig"]], device="cpu")
    t = 30 * h
    assert b.d["sig"].numpy()[0, 0] == pytest.approx(G * th * rate * (1 - math.exp(-t / th)), rel=1e-10)


def test_dried_segment_turns_elastic_with_a_solid_modulus(wp):
    """jet.solid_modulus_Pa: a segment that dries to solid_fraction in this step becomes elastic (G = the
    solid modulus, θ = SOLID_THETA = 1 s) and keeps it; one still wet follows the rheology law; with 0 the
    dried segment keeps the law's G = μ/θ at c_p = solid_fraction (the dissertation)."""

    for solid in (0.0, 3e7):
        cfg = base_cfg(evaporation=True, vapor_excess=0.5, solid_modulus=solid)
        b = JetBatch([cfg], "cpu")
        vmin = b.h["vol0"][0, 0] * cfg.cp0 / cfg.solid_fraction
        b.h["vol"][0, 0] = 1.0001 * vmin  # one step of this evaporation dries it
        b.h["v"][0, 0] = [0.0, 0.0, -1.0]
        b.upload()
        b.d["dt"].assign(np.array([1e-3]))
        d = b.d
        launch = lambda: wp.launch(evaporate, (1, b.C), inputs=[d["dt"], d["n"], b.params, d["x"], d["v"],  # noqa: E731
                                                                   d["vol0"]], outputs=[d["vol"], d["G"], d["theta"]],
                                    device="cpu")
        launch()
        assert d["vol"].numpy()[0, 0] == pytest.approx(vmin, rel=1e-12)
        cp = cfg.solid_fraction
        mu = cfg.viscosity * 10 ** (cfg.viscosity_B * (cp**cfg.viscosity_m - cfg.cp0**cfg.viscosity_m))
        th = cfg.relaxation_time * cp / cfg.cp0
        want = (solid, 1.0) if solid else (mu / th, th)
        for _ in range(2):  # and it stays so (a dry segment no longer evaporates)
            assert d["G"].numpy()[0, 0] == pytest.approx(want[0], rel=1e-12)
            assert d["theta"].numpy()[0, 0] == pytest.approx(want[1], rel=1e-12)
            launch()


def test_pumped_fluid_does_not_stretch_the_top_segment(wp):
    """jet.feed = "pump": a top segment that grows exactly as fast as the pumped fluid fills it (constant
    cross-section, l̇ = Q/A) carries no stress (the feed term of ``maxwell_exact``), while the same growth
    of a drawn segment (no feed) stretches it; the pump adds Q dt of fresh fluid and dilutes σ by volume."""

    th, G0, a0, l0, h = 1e-3, 1e4, 1e-4, 1e-3, 1e-6
    for feed, stressed in (("pump", False), ("drawn", True)):
        cfg = base_cfg(viscosity=G0 * th, relaxation_time=th, nozzle_radius=a0, insert_length=l0,
                       flow_rate=1e-9, feed=feed)
        b = JetBatch([cfg], "cpu")
        A = math.pi * a0**2
        U = cfg.flow_rate / A  # the growth rate that the pumped fluid fills
        noz = b.nozzle[0]
        x_old = wp.zeros((1, b.C), dtype=wp.vec3d)
        x_new = wp.zeros((1, b.C), dtype=wp.vec3d)
        b.d["dt"].assign([h])
        for k in range(30):
            x_old.assign(np.tile(noz - [0, 0, l0 + U * k * h], (1, b.C, 1)))
            x_new.assign(np.tile(noz - [0, 0, l0 + U * (k + 1) * h], (1, b.C, 1)))
            wp.launch(maxwell_exact, (1, b.C), inputs=[b.d["dt"], b.d["n"], b.params, x_old, x_new, b.d["G"],
                                                         b.d["theta"], b.d["vol"]], outputs=[b.d["sig"]], device="cpu")
            if feed == "pump":
                wp.launch(pump, 1, inputs=[b.d["dt"], b.d["n"], b.params],
                          outputs=[b.d["vol"], b.d["vol0"], b.d["sig"], b.d["pump_work"]], device="cpu")
        sig = float(b.d["sig"].numpy()[0, 0])
        strain = U * 30 * h / l0  # 0.096: what a drawn segment is stretched by
        if stressed:
            assert sig > 0.5 * G0 * strain
            assert b.d["vol"].numpy()[0, 0] == pytest.approx(A * l0, rel=1e-12)
        else:
            assert abs(sig) < 1e-3 * G0 * strain  # second order in Q dt / V only
            assert b.d["vol"].numpy()[0, 0] == pytest.approx(A * (l0 + U * 30 * h), rel=1e-12)
            assert b.d["vol0"].numpy()[0, 0] == pytest.approx(A * (l0 + U * 30 * h), rel=1e-12)


def test_pump_feed_conserves_what_the_pump_delivers():
    """jet.feed = "pump": the fluid in flight is the initial column plus Q t (nothing is created by
    insertion, which only cuts the top segment: volume and charge exactly conserved by each cut)."""
    cfg = base_cfg(**{**PS, "charge_density": 30.0, "nozzle_radius": 15e-6, "initial_length": 2e-3,
                      "feed": "pump", "needle_radius": 150e-6, "integrator": "symplectic"})
    b = JetBatch([cfg], "cpu")
    V_start = _totals(b)[0]
    b = _spin(cfg, 400, until=lambda b: b.logs[0].inserted > 30)
    lg = b.logs[0]
    assert lg.inserted > 30 and not lg.landed_t
    V, _, q_all, q_fed, _ = _totals(b)
    np.testing.assert_allclose(V, V_start + cfg.flow_rate * b.t[0], rtol=1e-9)
    np.testing.assert_allclose(lg.fed_volume, V, rtol=1e-9)
    np.testing.assert_allclose(q_all, q_fed, rtol=1e-12)
    before = _totals(b)
    b.split_at_nozzle(0, 0.25 * cfg.insert_length)
    b.upload()
    after = _totals(b)
    for x0, x1 in zip(before[:4], after[:4]):
        np.testing.assert_allclose(x1, x0, rtol=1e-12)
    assert np.linalg.norm(b.h["x"][0, int(b.n[0]) - 1] - b.nozzle[0]) == pytest.approx(0.25 * cfg.insert_length,
                                                                                         rel=0.5)


def _needle(wp, cfg, pts):
    @wp.kernel
    def k(params: wp.array(dtype=JetParams), x: wp.array(dtype=wp.vec3d), out: wp.array(dtype=wp.vec3d)):
        i = wp.tid()
        out[i] = needle_field(x[i], params[0])

    b = JetBatch([cfg], "cpu")
    out = wp.zeros(len(pts), dtype=wp.vec3d)
    wp.launch(k, len(pts), inputs=[b.params, wp.array(np.asarray(pts, np.float64), dtype=wp.vec3d)], outputs=[out])
    return out.numpy()


def test_needle_field_is_the_point_plane_solution(wp):
    """jet.needle_radius: the field is −∇φ of φ = V₀ artanh η / artanh η₀ (finite differences of φ),
    divergence-free (a Laplace solution), normal to the grounded collector, and at the tip equals the
    classical 2 V₀ / (R ln(4H/R)) (Mason 1955) for R ≪ H."""
    H, V0, R = 0.1, 11e3, 150e-6
    cfg = base_cfg(voltage=V0, distance=H, needle_radius=R)
    a = math.sqrt(H * (H + R))
    eta0 = H / a

    def phi(p):
        rm = np.linalg.norm(p - [0, 0, -a], axis=-1)
        rp = np.linalg.norm(p - [0, 0, a], axis=-1)
        return V0 * np.arctanh((rm - rp) / (2 * a)) / math.atanh(eta0)

    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(-0.02, 0.02, (40, 2)), rng.uniform(0.005, 0.095, 40)])
    E = _needle(wp, cfg, pts)
    d = 1e-7
    grad = np.stack([(phi(pts + d * e) - phi(pts - d * e)) / (2 * d) for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(E, -grad, rtol=1e-5, atol=1e-6 * np.abs(E).max())
    div = sum((_needle(wp, cfg, pts + d * e)[:, k] - _needle(wp, cfg, pts - d * e)[:, k]) / (2 * d)
              for k, e in enumerate(np.eye(3)))
    assert np.abs(div).max() < 1e-5 * np.abs(E).max() / 1e-2  # vs |E|/L over the 1 cm scale of the field
    on_plane = _needle(wp, cfg, np.column_stack([rng.uniform(-0.05, 0.05, (10, 2)), np.zeros(10)]))
    assert np.abs(on_plane[:, :2]).max() < 1e-12 * np.abs(on_plane[:, 2]).max()
    assert np.all(on_plane[:, 2] < 0)  # toward the collector
    tip = _needle(wp, cfg, [[0.0, 0.0, H - 1e-9]])[0]
    assert -tip[2] == pytest.approx(2 * V0 / (R * math.log(4 * H / R)), rel=2e-3)
    assert -tip[2] > 50 * V0 / H  # the needle's field is far stronger than the uniform one at the tip


def _curvature(wp, a, b, c):
    @wp.kernel
    def k(a: wp.array(dtype=wp.vec3d), b: wp.array(dtype=wp.vec3d), c: wp.array(dtype=wp.vec3d),
          out: wp.array(dtype=wp.vec3d)):
        i = wp.tid()
        out[i] = curvature_vector(a[i], b[i], c[i])

    arr = [wp.array(np.asarray(p, np.float64), dtype=wp.vec3d) for p in (a, b, c)]
    out = wp.zeros(len(a), dtype=wp.vec3d)
    wp.launch(k, len(a), inputs=arr, outputs=[out])
    return out.numpy()


def test_curvature_on_a_circle(wp):
    """Three points of a circle of radius R (random plane, centre, spacing): k ĉ = (centre − b)/R²."""
    rng = np.random.default_rng(0)
    n = 50
    R = 10 ** rng.uniform(-6, -1, n)
    centre = rng.normal(size=(n, 3)) * 1e-2
    e1 = rng.normal(size=(n, 3))
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(e1, rng.normal(size=(n, 3)))
    e2 /= np.linalg.norm(e2, axis=1)[:, None]
    t0, dt = rng.uniform(0, 2 * np.pi, n), rng.uniform(0.05, 1.0, n)
    pts = [centre + R[:, None] * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2) for t in (t0 - dt, t0, t0 + dt)]
    kc = _curvature(wp, *pts)
    want = (centre - pts[1]) / R[:, None] ** 2
    np.testing.assert_allclose(kc, want, rtol=1e-6, atol=1e-9 * np.abs(want).max())
    line = [np.array([[0, 0, 0.0]]), np.array([[0, 0, 1.0]]), np.array([[0, 0, 2.0]])]
    assert np.all(_curvature(wp, *line) == 0.0)


@pytest.mark.parametrize("form", ["quadratic", "linear"])
def test_coulomb_against_brute_force(form):
    """The derivative kernel's Coulomb part (all else switched off) equals a numpy double loop over
    random beads, with the nozzle charge and the softening by the beads' radii: R² + s²(a_i² + a_k²), or
    JETSPIN's (R + s max(a_i, a_k))² with the nozzle's radius a₀ as its own."""
    rng = np.random.default_rng(3)
    cfg = base_cfg(coulomb_softening=0.7, voltage=0.0, viscosity=1e-3, coulomb_softening_form=form)
    b = JetBatch([cfg], "cpu")
    n = 40
    for _ in range(n - 1):
        b.append_at_nozzle(0, 1e-3)
    h = b.h
    h["x"][0, :n] = rng.uniform(-1e-3, 1e-3, (n, 3)) + [0, 0, 0.5]
    h["vol"][0, :n] = h["vol0"][0, :n] = rng.uniform(1e-12, 1e-11, n)
    h["frozen"][0, 5] = 2  # a landed bead is grounded
    b.upload()
    b.rate_stage(0.0, "z", "k0")
    m, q, soft = (b.d[k].numpy()[0, :n] for k in ("m", "q", "soft"))
    qn = float(b.d["q_noz"].numpy()[0])
    acc = b.d["k0v"].numpy()[0, :n]
    x = h["x"][0, :n]
    noz = np.array([0, 0, 1.0])
    s2 = 0.7**2
    for i in range(n):
        if i == 5:
            continue
        def field(xk, qk, ak):
            d = x[i] - xk
            if form == "linear":
                r = np.linalg.norm(d)
                return qk * d / (4 * np.pi * EPS0 * (r + 0.7 * max(soft[i], ak)) ** 2 * r)
            return qk * d / (4 * np.pi * EPS0 * (np.sum(d**2) + s2 * (soft[i] ** 2 + ak**2)) ** 1.5)

        e = field(noz, qn, cfg.nozzle_radius if form == "linear" else 0.0)
        for k in range(n):
            if k not in (i, 5):
                e = e + field(x[k], q[k], soft[k])
        # the Maxwell stress is zero and viscosity tiny: the only other force is none
        np.testing.assert_allclose(acc[i], q[i] * e / m[i], rtol=1e-9)


def _axial_self_field(n, slender, L=1e-2, lam0=1e-7, grad=1e-5):
    """E_z (V/m) from the derivative kernel at the middle bead of a straight vertical chain of n beads over L
    (m) with charge per length λ0 + grad·s (C/m, C/m²), the nozzle charge's own field taken off."""
    cfg = base_cfg(voltage=0.0, viscosity=1e-3, slender_coulomb=slender)
    b = JetBatch([cfg], "cpu")
    for _ in range(n - 1):
        b.append_at_nozzle(0, 1e-3)
    h = b.h
    s = np.linspace(0.0, L, n)
    w = np.full(n, L / (n - 1))
    w[[0, -1]] *= 0.5
    h["x"][0, :n] = np.c_[np.zeros(n), np.zeros(n), 0.4 + s]
    h["vol"][0, :n] = h["vol0"][0, :n] = (lam0 + grad * s) * w / cfg.charge_density
    b.upload()
    b.rate_stage(0.0, "z", "k0")
    m, q = (b.d[k].numpy()[0, :n] for k in ("m", "q"))
    i = n // 2
    x = h["x"][0, i]
    noz = np.array([0, 0, 1.0])
    e_noz = float(b.d["q_noz"].numpy()[0]) * (x - noz)[2] / (4 * np.pi * EPS0 * np.sum((x - noz) ** 2) ** 1.5)
    d = s[1] - s[0]  # the thread's radius at bead i: the mean cross-section of its two segments
    return float(b.d["k0v"].numpy()[0, i, 2]) * m[i] / q[i] - e_noz, q[i - 1:i + 2], d, np.sqrt(
        0.5 * (h["vol"][0, i] + h["vol"][0, i - 1]) / d / np.pi)


def test_slender_coulomb_converges_where_the_bead_sum_does_not():
    """A straight thread with a graded charge per length: the bead-bead Coulomb sum's axial field at its
    middle grows like ln(1/Δ) under refinement (the near field cut off at the spacing); with
    ``slender_coulomb`` the kernel adds −ln(Δ/a) λ′/(2π ε₀) (checked against that closed form from the
    beads' charges) and the field converges at first order: each halving of Δ moves it half as much as the
    one before, 4e-4 of it at the last (the plain sum: 0.1 every time)."""
    plain = [_axial_self_field(n, False)[0] for n in (101, 201, 401, 801)]
    fixed = [_axial_self_field(n, True) for n in (101, 201, 401, 801)]
    # the sum drifts by ~ λ′ ln 2 / (2π ε₀) per halving of Δ
    drift = np.diff(plain)
    np.testing.assert_allclose(drift, -1e-5 * np.log(2) / (2 * np.pi * EPS0), rtol=0.05)
    e = np.array([f[0] for f in fixed])
    step = np.abs(np.diff(e))
    np.testing.assert_allclose(step[:-1] / step[1:], 2.0, rtol=0.1)  # first order in Δ
    assert step[-1] < 1e-3 * abs(e[-1]) < 0.01 * abs(drift[-1])
    for (ef, (qd, qi, qu), d, a), ep in zip(fixed, plain):
        lam_u, lam_d = 0.5 * (qi + qu) / d, 0.5 * (qd + qi) / d
        want = -np.log(d / a) * (lam_u - lam_d) / d / (2 * np.pi * EPS0)
        np.testing.assert_allclose(ef - ep, want, rtol=1e-7)  # a difference of two ~10x larger sums


def _spin(cfg, frames, until=lambda b: False):
    """Frames of one jet, stopping before it finishes (a finished jet is no longer updated)."""
    b = JetBatch([cfg], "cpu")
    for _ in range(frames):
        b.frame()
        assert not b.logs[0].done, "the jet landed: test fewer frames"
        if until(b):
            break
    return b


def _totals(b):
    """(Σ V in flight, Σ m + the nozzle's half, Σ q + nozzle, ρ_q Σ V0, momentum Σ m v) of jet 0."""
    n = int(b.n[0])
    c = b.cfgs[0]
    m, q = b.d["m"].numpy()[0, :n], b.d["q"].numpy()[0, :n]
    V, V0 = b.h["vol"][0, :n], b.h["vol0"][0, :n]
    grounded = b.h["frozen"][0, :n] != 0
    q_all = q.sum() + float(b.d["q_noz"].numpy()[0]) + 0.5 * c.charge_density * (
        V0[grounded] + np.concatenate([[0], V0[:-1]])[grounded]).sum()
    return V.sum(), m.sum() + 0.5 * c.density * V[-1], q_all, c.charge_density * V0.sum(), \
        (m[:, None] * b.h["v"][0, :n]).sum(0)


# Table 2.1 as printed, at Yarin's 1 C/L from 150 µm: 831× the charge bound (refused as a scene), a violent,
# fast jet for the bookkeeping tests (conservation, landings, batches); the once-a-frame insertion check it
# was built with keeps it landing (checked every step, it is thrown back past the nozzle at once)
PS = dict(insertion_check="frame", voltage=11e3, distance=0.1, flow_rate=0.5e-6 / 3600, nozzle_radius=150e-6, cp0=0.25, density=1060.0,
          charge_density=1000.0, viscosity=1000.0, relaxation_time=0.01, surface_tension=0.07,
          perturbation_frequency=1591.5, perturbation_amplitude=10e-6, insert_length=100e-6, max_segment=4e-3,
          coulomb_softening=1.0, insertion=True)


def test_refinement_conserves_volume_mass_charge_momentum():
    b = _spin(base_cfg(**PS), 200, until=lambda b: b.logs[0].refined > 5)
    assert b.logs[0].refined > 5  # the jet has stretched past the refinement length
    before = _totals(b)
    c = b.cfgs[0]
    b.cfgs[0] = c.with_(max_segment=0.3 * c.max_segment)
    b.refine(0)
    b.upload()
    after = _totals(b)
    assert b.logs[0].refined > 0
    for x0, x1 in zip(before, after):
        np.testing.assert_allclose(x1, x0, rtol=1e-12, atol=1e-30)


def test_refinement_leaves_dried_segments_whole():
    """A segment dried to the solid fraction is not split (splitting a dried loop as it is drawn out
    halved its beads' mass without end: 6e-29 kg beads flung away at km/s); the wet ones are, and the
    totals are conserved as before."""
    b = _spin(base_cfg(**PS, evaporation=True), 200, until=lambda b: b.logs[0].refined > 5)
    c = b.cfgs[0]
    b.cfgs[0] = c = c.with_(max_segment=0.3 * c.max_segment)
    n = int(b.n[0])
    from warpfiber.jet.config import segment_lengths
    long = np.flatnonzero(segment_lengths(b.h["x"][0, :n], b.nozzle[0]) > c.max_segment)
    long = long[(long < n - 1) & (b.h["frozen"][0, long] == 0)]
    assert len(long) >= 4
    dried = long[::2]
    b.h["vol"][0, dried] = b.h["vol0"][0, dried] * c.cp0 / c.solid_fraction  # at the evaporation floor
    b.upload()  # the masses of the dried state
    ids = b.h["id"][0, :n].copy()
    before = _totals(b)
    r0 = b.logs[0].refined
    b.refine(0)
    b.upload()
    lg = b.logs[0]
    assert lg.dry_unsplit == len(dried) and lg.refined - r0 == len(long) - len(dried)
    ids1 = list(b.h["id"][0, : int(b.n[0])])
    for i in dried:  # a dried segment's two beads are still neighbours
        k = ids1.index(ids[i])
        assert ids1[k + 1] == ids[i + 1]
    for x0, x1 in zip(before, _totals(b)):
        np.testing.assert_allclose(x1, x0, rtol=1e-12, atol=1e-30)


def test_insertion_and_evaporation_bookkeeping():
    """Fluid in flight + landed = fed − evaporated; charge never evaporates (Σ q = ρ_q Σ V0); the
    polymer volume c_p V is conserved through evaporation; masses are the fluid's."""
    cfg = base_cfg(**PS, evaporation=True, vapor_excess=3e-2)  # 100x the solvent's, to see it
    b = _spin(cfg, 300, until=lambda b: b.logs[0].inserted > 5)
    lg = b.logs[0]
    n = int(b.n[0])
    V, V0 = b.h["vol"][0, :n], b.h["vol0"][0, :n]
    assert lg.inserted > 1 and V.sum() < V0.sum()  # fed, and evaporated
    tot = _totals(b)
    np.testing.assert_allclose(tot[2], tot[3], rtol=1e-12)  # charge follows the fed fluid only
    np.testing.assert_allclose(tot[1], cfg.density * V.sum(), rtol=1e-12)
    cp = cfg.cp0 * V0 / V
    assert np.all(cp >= cfg.cp0 - 1e-15) and np.all(cp <= cfg.solid_fraction + 1e-12)
    # nothing is lost except by landing (pruned beads' fluid is on the collector): with no landing yet
    if not lg.landed_t:
        np.testing.assert_allclose(V0.sum(), lg.fed_volume, rtol=1e-12)
    # rheology follows the concentration: μ/μ₀ = 10^{B (c_p^m − c_p0^m)}, θ/θ₀ = c_p/c_p0
    G, th = b.h["G"][0, :n], b.h["theta"][0, :n]
    mu = G * th
    np.testing.assert_allclose(th, cfg.relaxation_time * cp / cfg.cp0, rtol=1e-9)
    np.testing.assert_allclose(mu, cfg.viscosity * 10 ** (cfg.viscosity_B * (cp**cfg.viscosity_m - cfg.cp0**cfg.viscosity_m)),
                               rtol=1e-9)


def test_viscosity_at_a_reference_concentration_follows_the_evaporation_law():
    """jet.viscosity_reference_wt: μ₀, θ₀ at concentration_wt come from the values at c_ref by the same law
    that evaporation then applies from c_p0, so μ(c_p) = μ_ref 10^{B (c_p^m − c_ref^m)} whatever c_p0 the
    jet starts at (path independence); at c_p0 = c_ref nothing changes; 0 = off. (Yarin's law; the
    entangled one: test_entangled_rheology_follows_its_power_law.)"""
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.rheology": "yarin"})
    B, m = sc["jet"]["viscosity_B"], sc["jet"]["viscosity_m"]
    mu_ref, th_ref = sc["jet"]["viscosity_Pa_s"], 1e-3 * sc["jet"]["relaxation_time_ms"]
    at = lambda c, ref: JetConfig.from_scene(sc.with_overrides(  # noqa: E731
        {"jet.concentration_wt": c, "jet.viscosity_reference_wt": ref}))
    assert at(0.25, 0.25).viscosity == pytest.approx(mu_ref, rel=1e-14)
    assert at(0.20, 0.0).viscosity == mu_ref  # off: the values are at concentration_wt
    for c in (0.20, 0.30):
        cfg = at(c, 0.25)
        assert cfg.viscosity == pytest.approx(mu_ref * 10 ** (B * (c**m - 0.25**m)), rel=1e-12)
        assert cfg.relaxation_time == pytest.approx(th_ref * c / 0.25, rel=1e-12)
        # evaporating the 20 % solution to 30 % reaches the 30 % solution's viscosity and θ
        c_end = 0.30
        mu_evap = cfg.viscosity * 10 ** (cfg.viscosity_B * (c_end**m - cfg.cp0**m))
        assert mu_evap == pytest.approx(at(c_end, 0.25).viscosity, rel=1e-12)
        assert cfg.relaxation_time * c_end / cfg.cp0 == pytest.approx(at(c_end, 0.25).relaxation_time, rel=1e-12)
    assert at(0.30, 0.25).viscosity > mu_ref > at(0.20, 0.25).viscosity  # thicker solution, more viscous


def test_landed_polymer_fraction_and_dry_diameter():
    """Each landing records the polymer weight fraction c_p = c_p0 V0/V of the bead's segments: exactly
    c_p0 without evaporation, within [c_p0, solid_fraction] with it; the dry diameter is the wet one
    times √(c_p ρ/ρ_p) (the polymer's volume at the same length), in the summary and /jet/deposits."""
    from warpfiber.jet import jet_arrays

    for evap in (False, True):
        cfg = base_cfg(**PS, evaporation=evap, vapor_excess=3e-2, polymer_density=1200.0)
        b = JetBatch([cfg], "cpu")
        b.run()
        lg = b.logs[0]
        cp = np.array(lg.landed_cp)
        assert len(cp) >= 1
        if evap:
            assert np.all(cp >= cfg.cp0 - 1e-15) and np.all(cp <= cfg.solid_fraction + 1e-12)
            assert cp.max() > cfg.cp0 * 1.01  # it did dry in flight
        else:
            np.testing.assert_allclose(cp, cfg.cp0, rtol=1e-12)
        s = jet_summary(cfg, lg, int(b.n[0]))
        assert s["polymer_fraction"] == lg.first_land["cp"]
        assert s["fiber_diameter_dry_um"] == pytest.approx(
            s["fiber_diameter_um"] * np.sqrt(s["polymer_fraction"] * cfg.density / 1200.0), rel=1e-12)
        arrays, _ = jet_arrays(lg)
        np.testing.assert_array_equal(arrays["jet/deposits/polymer_fraction"], cp)


def test_end_and_field_numbers_closed_form():
    """Π_end = ρ_q² a₀²/(4 ε₀ G) and Π_field = ρ_q E H / G of Table 2.1 at Yarin's 1 C/L (G = 1e5 Pa):
    1e6 · 2.25e-8 / (4 ε₀ · 1e5) and 1e3 · 1.1e5 · 0.1 / 1e5."""
    cfg = base_cfg(**PS)
    assert cfg.modulus == pytest.approx(1e5)
    assert cfg.end_number == pytest.approx(1e6 * (150e-6) ** 2 / (4 * EPS0 * 1e5), rel=1e-12)
    assert cfg.end_number == pytest.approx(6353, rel=1e-3)
    assert cfg.field_number == pytest.approx(110.0, rel=1e-12)
    half = cfg.with_(charge_density=0.5 * cfg.charge_density, nozzle_radius=2 * cfg.nozzle_radius)
    assert half.end_number == pytest.approx(cfg.end_number, rel=1e-12)  # ∝ (ρ_q a₀)²


def test_line_charge_bound_closed_forms():
    """The charge per length a column at the needle's potential can carry: 2π ε₀ V₀/ln(2H/a) is the
    thin limit of a conducting cylinder over a grounded plane, 2π ε₀ V₀/arccosh(H/a) (within (a/H)² ·
    1/ln); max_start_radius inverts it (ρ_q π a² = the bound there); charge_for_speed inverts the energy
    estimate; Table 2.1 at 1 C/L is 831× the bound and its energy speed √(2 ρ_q V₀/ρ) = 144 m/s."""
    from warpfiber.jet.config import charge_for_speed, energy_speed, line_charge_bound, max_start_radius

    V, H = 11e3, 0.1
    for a in (1e-5, 3e-5, 1.5e-4):
        exact = 2 * math.pi * EPS0 * V / math.acosh(H / a)
        assert line_charge_bound(V, H, a) == pytest.approx(exact, rel=1e-6)
    for rho_q in (19.3, 1000.0, 0.5):
        a = max_start_radius(rho_q, V, H)
        assert rho_q * math.pi * a * a == pytest.approx(line_charge_bound(V, H, a), rel=1e-12)
    assert energy_speed(charge_for_speed(20.0, V, 1060.0), V, 1060.0) == pytest.approx(20.0, rel=1e-12)
    cfg = base_cfg(**PS)
    assert cfg.line_charge == pytest.approx(1000.0 * math.pi * 150e-6**2, rel=1e-12)
    assert cfg.charge_ratio == pytest.approx(831.1, rel=1e-3)
    assert cfg.energy_speed == pytest.approx(math.sqrt(cfg.feed_speed**2 + 2 * 1000.0 * V / 1060.0), rel=1e-12)
    assert cfg.energy_speed == pytest.approx(144.1, rel=1e-3)


def test_a_jet_beyond_the_charge_bound_is_refused(capsys):
    """Table 2.1's 1 C/L at a 150 µm start (831× the bound) is refused with the numbers and what to change,
    naming the key; jet.charge_check = "warn" runs it (with a warning at the run); a start between 1× and
    the 4× limit is accepted and warned about when it runs; the bundled jets are within the bound."""
    old = {"jet.charge_density_C_L": 1.0, "jet.nozzle_radius_um": 150.0}
    with pytest.raises(wf.BadInputError, match=r"831× the 8.5e-08 C/m.*≤ 0.0012 C/L.*≤ 4.26 µm.*0.0193 C/L for "
                                               r"20 m/s.*charge_check") as e:
        wf.load_scene("ps-jet").with_overrides(old)
    assert e.value.key == "jet.charge_density_C_L"
    with pytest.raises(wf.BadInputError, match=r"40.7× the 6.95e-08 C/m"):  # the bundled 30 µm start at 1 C/L
        wf.load_scene("ps-jet").with_overrides({"jet.charge_density_C_L": 1.0})
    sc = wf.load_scene("ps-jet").with_overrides({**old, "jet.charge_check": "warn"})
    assert sc["jet"]["charge_check"] == "warn"
    # 2× the bound: accepted at load, warned about by the run (one frame is enough to see the warning)
    two = wf.load_scene("ps-jet").with_overrides({"jet.nozzle_radius_um": 30.0 * math.sqrt(2 / 0.785)})
    cfg = JetConfig.from_scene(two)
    assert 1.5 < cfg.charge_ratio < 2.5
    capsys.readouterr()
    with pytest.raises(wf.SimulationError, match="max_time_ms"):
        wf.run(two.with_overrides({"jet.max_time_ms": 1e-3}), device="cpu")
    assert "warning: the jet starts with λ₀" in capsys.readouterr().err
    for name in ("ps-jet", "pcl-jet", "ps-cone-jet", "pcl-cone-jet", "ps-process", "ps-cone-process"):  # not jetspin-pvp
        sc = wf.load_scene(name)
        if sc.kind == "jet":
            assert JetConfig.from_scene(sc).charge_ratio < 1.0, name


def test_initial_jet_is_the_same_at_every_resolution():
    """jet.initial_length: the column hanging at t = 0 has the same length, fluid, mass and charge at
    every insertion length (only its cut changes), evenly cut and straight below the top bead; with
    0 it is one insertion length (the old start, whose hanging mass scales with the resolution)."""
    L0, a0 = 2e-3, PS["nozzle_radius"]
    totals = []
    for ins in (200e-6, 100e-6, 30e-6):
        b = JetBatch([base_cfg(**{**PS, "insert_length": ins, "initial_length": L0})], "cpu")
        n = int(b.n[0])
        assert n == round(L0 / ins)
        z = b.h["x"][0, :n, 2]
        np.testing.assert_allclose(np.diff(np.append(z, PS["distance"])), L0 / n, rtol=1e-9)
        assert np.abs(b.h["x"][0, : n - 1, :2]).max() == 0.0  # only the top bead carries the perturbation
        totals.append(_totals(b)[:3])
    np.testing.assert_allclose(totals[0][0], math.pi * a0**2 * L0, rtol=1e-12)
    for t in totals[1:]:
        np.testing.assert_allclose(t, totals[0], rtol=1e-12)
    old = JetBatch([base_cfg(**{**PS, "insert_length": 50e-6})], "cpu")
    assert int(old.n[0]) == 1 and old.h["x"][0, 0, 2] == pytest.approx(PS["distance"] - 50e-6)
    with pytest.raises(wf.BadInputError, match="shorter than") as e:
        wf.load_scene("ps-jet").with_overrides({"jet.initial_length_um": 1e5})  # the whole 10 cm gap
    assert e.value.key == "jet.initial_length_um"


def test_straight_jet_stays_straight_and_perturbed_one_bends():
    """Without the nozzle perturbation the jet stays on its axis (to round-off); with it the lateral
    excursion grows far beyond the perturbation amplitude (the bending instability)."""
    straight = _spin(base_cfg(**{**PS, "perturbation_amplitude": 0.0}), 150, until=lambda b: b.t[0] > 1e-4)
    n = int(straight.n[0])
    assert n > 10
    assert np.abs(straight.h["x"][0, :n, :2]).max() < 1e-12
    bent = _spin(base_cfg(**PS), 150, until=lambda b: b.t[0] > 1e-4)
    m = int(bent.n[0])
    r = np.hypot(*bent.h["x"][0, :m, :2].T)
    assert r.max() > 20 * PS["perturbation_amplitude"]


def _check_energy(cfg, s):
    """A jet within the charge bound lands no faster than the work of the field plus its own column's
    potential allow, on the charge of what arrives: v ≤ √(2 ρ_q V₀ (1 + λ₀/λ_max) r/ρ) (λ₀/λ_max bounds the
    self-potential over V₀; r = c_p/c_p0 ≤ solid_fraction/c_p0, the fed mass over the dried mass that carries the
    same charge: the solvent's share of the work left with it), and at more than a third of the field's work
    on the wet fluid (viscous losses do not eat it all). Yarin's 1 C/L landed at ~600 m/s against 144 m/s (wet;
    273 m/s dry): this fails for a charge the physics forbids. At the probe plane, bead by bead at its own c_p:
    the stream carries at most that share of the work (until 2026-12-24 this used the wet bound, which a dried
    stream may pass: ps-cone-jet at 50 µm, 31.9 m/s against 24.95 wet and 47.3 dry)."""
    top = cfg.energy_speed_dry * math.sqrt(1.0 + cfg.charge_ratio)
    probe = [s["probe_speed_m_s"]] if "probe_speed_m_s" in s else []  # the stream above the collector too
    for v in [s["deposition_velocity_m_s"], s["deposition_velocity_median_m_s"]] + probe:
        assert cfg.energy_speed / 3 < v < top
    if "probe_energy_fraction" in s:
        assert 0.1 < s["probe_energy_fraction"] < 1.0 + cfg.charge_ratio
        assert s["probe_speed_m_s"] < s["probe_energy_speed_m_s"] * math.sqrt(1.0 + cfg.charge_ratio)


def test_bundled_ps_jet_coarse():
    """ps-jet (Table 2.1 at the charge of its 20 m/s landing, 30 µm start) at 200 µm insertion lands and keeps
    landing; physics checks: the pumped fluid exactly (feed ratio 1), landing speeds within the energy
    bounds, the dry stream obeys the polymer flux, the leading bead (the start column's end) is far
    fatter than the stream, and the bundled steady window (jet.stream_start = "steady") lands the pump's rate
    within its whipping's bunching (the 0.5 ms from the first landing: > 4×, the start column)."""
    sc = wf.load_scene("ps-jet").with_overrides({"jet.insert_length_um": 200.0, "jet.max_segment_um": 8000.0})
    res = wf.run(sc, device="cpu")
    s = res.summary
    cfg = JetConfig.from_scene(sc)
    assert cfg.charge_ratio < 1.0
    assert s["kind"] == "jet" and s["n_landed"] > 20 and s["feed_ratio"] == pytest.approx(1.0, rel=1e-9)
    assert s["charge_ratio"] == pytest.approx(cfg.charge_ratio) and s["energy_speed_m_s"] == cfg.energy_speed
    _check_energy(cfg, s)
    _check_dry_stream(cfg, s)
    assert s["fiber_diameter_um"] > 5 * s["fiber_diameter_median_um"]
    assert s["stream_start_ms"] == pytest.approx(2 * s["flight_time_ms"]) and s["n_stream"] > 100
    assert 0.7 < s["stream_mass_ratio"] < 1.5
    assert res["jet/snapshots/offsets"][-1] == len(res["jet/snapshots/radius_m"])
    assert np.all(np.isfinite(res["jet/snapshots/position_m"]))


def test_bundled_ps_cone_jet_coarse():
    """ps-cone-jet at 300 µm insertion lands and keeps landing; physics checks: the jet carries exactly
    the pumped fluid (feed ratio 1), the landed stream is far thinner than the jet leaving the cone,
    and its diameter obeys the mass flux of a steady jet, Q = π a² v, within a factor 2 (a drawn feed
    at 200 µm lands beads of < 0.01 µm: the check can fail), and the leading bead lands later
    than the stream's speed alone would carry it (the jet starts from rest and accelerates)."""
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                      "jet.collect_ms": 0.5, "jet.stream_start": "landing"})
    cfg = JetConfig.from_scene(sc)
    s = wf.run(sc, device="cpu").summary
    assert s["feed"] == "pump" and s["feed_ratio"] == pytest.approx(1.0, rel=1e-9)
    assert cfg.end_number < 0.22
    assert s["n_landed"] > 50
    d, v = s["fiber_diameter_median_um"], s["deposition_velocity_median_m_s"]
    assert d < 0.5 * 2e6 * cfg.nozzle_radius
    d_flux = 2e6 * math.sqrt(cfg.flow_rate / (math.pi * v))
    assert 0.5 < d / d_flux < 2.0
    _check_dry_stream(cfg, s)
    _check_energy(cfg, s)
    assert s["probe_stream_crossings"] > 10  # the bundled scene's plane 5 mm above the collector
    assert s["flight_time_ms"] * 1e-3 > cfg.distance / v
    # the first 0.5 ms of landings still drain the start: more polymer lands than the pump feeds
    assert s["stream_flux_ratio"] > 1.2


def test_a_long_window_lands_a_steady_stream():
    """ps-cone-jet (300 µm insertion) watched for 10 ms after the first landing: the landed stream's polymer
    flux, π a_dry² v ρ_p of its medians, is what the pump feeds, Q ρ c_p0, within 10 % (polymer is conserved
    through a steady jet; the 0.5 ms window of the test above gives > 1.2)."""
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                      "jet.collect_ms": 10.0, "jet.stream_start": "landing"})
    s = wf.run(sc, device="cpu").summary
    assert s["n_landed"] > 300 and s["fragment_fraction"] == 0.0
    assert s["stream_flux_ratio"] == pytest.approx(1.0, abs=0.1)
    # by bookkeeping (the landed beads' fluid, not the medians) the window still drains a fixed excess the
    # jet held at its first landing: 1 + t_excess / T, the same excess over twice the window
    s2 = wf.run(sc.with_overrides({"jet.collect_ms": 20.0}), device="cpu").summary
    r10, r20 = s["stream_mass_ratio"], s2["stream_mass_ratio"]
    assert 1.05 < r10 < 1.5 and 1.0 < r20 < r10
    assert (r20 - 1.0) * 20.0 == pytest.approx((r10 - 1.0) * 10.0, rel=0.2)


def test_a_steady_window_skips_the_start_up():
    """``jet.stream_start = "steady"`` starts the stream window one flight time after the first landing, when the
    fluid that left the nozzle after it arrives: over 2 ms the coarse ps-cone-jet's landed fluid is then what the
    pump feeds within 10 % (by bookkeeping, and through the probe plane), where the same 2 ms from the first
    landing drain the start-up column (> 1.5×). The window's beads all landed after its start, and the jet ran
    to the window's end."""
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                      "jet.collect_ms": 2.0, "jet.stream_start": "landing"})
    first = wf.run(sc, device="cpu").summary
    cfg = JetConfig.from_scene(sc.with_overrides({"jet.stream_start": "steady"}))
    b = JetBatch([cfg], "cpu")
    b.run()
    lg = b.logs[0]
    s = jet_summary(cfg, lg, int(b.n[0]))
    assert s["flight_time_ms"] == pytest.approx(first["flight_time_ms"], rel=1e-12)  # the same jet up to then
    assert s["stream_start_ms"] == pytest.approx(2.0 * s["flight_time_ms"], rel=1e-12)
    assert first["stream_start_ms"] == pytest.approx(first["flight_time_ms"], rel=1e-12)
    assert lg.t >= 1e-3 * s["stream_start_ms"] + cfg.collect_time
    t = np.array(lg.landed_t)
    assert s["n_stream"] == int(np.sum(t >= 1e-3 * s["stream_start_ms"])) > 50
    assert s["n_landed"] > s["n_stream"]
    assert first["stream_mass_ratio"] > 1.5
    assert s["stream_mass_ratio"] == pytest.approx(1.0, abs=0.1)
    assert s["probe_mass_ratio"] == pytest.approx(1.0, abs=0.1)


def test_a_stream_window_past_the_time_limit_is_named():
    """A steady window that would end after jet.max_time_ms stops with an error naming the window and the limit,
    not the leading bead (which landed)."""
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                      "jet.collect_ms": 2.0, "jet.stream_start": "steady",
                                                      "jet.max_time_ms": 8.0})
    with pytest.raises(wf.SimulationError, match="stream window.*max_time_ms = 8 ms"):
        wf.run(sc, device="cpu")


def test_landed_fluid_bookkeeping():
    """Every bead's fluid is recorded once as it lands (``JetLog.landed_vol0``, the fluid its segment left the
    nozzle with): landed + the segments still flying = everything fed, exactly."""
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                      "jet.collect_ms": 1.0, "jet.stream_start": "landing"})
    b = JetBatch([JetConfig.from_scene(sc)], "cpu")
    while b.frame():
        pass
    lg, n = b.logs[0], int(b.n[0])
    flying = b.h["frozen"][0, :n] == 0
    assert len(lg.landed_vol0) > 50 and (~flying).any()
    np.testing.assert_allclose(sum(lg.landed_vol0) + b.h["vol0"][0, :n][flying].sum(), lg.fed_volume, rtol=1e-12)


def _check_dry_stream(cfg, s):
    """The landed stream has dried (c_p at solid_fraction: the solid modulus holds it) and its dry diameter
    obeys the polymer's mass flux, Q c_p0 ρ = π a_dry² v ρ_p, within a factor 2."""
    assert s["polymer_fraction_median"] == pytest.approx(cfg.solid_fraction, rel=1e-9)
    v = s["deposition_velocity_median_m_s"]
    d_flux = 2e6 * math.sqrt(cfg.flow_rate * cfg.cp0 * cfg.density / (cfg.polymer_density * math.pi * v))
    assert 0.5 < s["fiber_diameter_dry_median_um"] / d_flux < 2.0


def test_bundled_pcl_cone_jet_coarse():
    """pcl-cone-jet (Table 3.1's PCL from a 10 µm cone start at 0.2 C/L, solid modulus 1e8 Pa) at
    300 µm insertion (at 400 µm its top is thrown back at 0.18 ms with the per-step insertion check): it lands, the stream is dry and obeys the polymer flux, and the leading bead
    (the start column's end) is far fatter than the stream."""
    sc = wf.load_scene("pcl-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                       "jet.collect_ms": 0.3})
    cfg = JetConfig.from_scene(sc)
    assert cfg.end_number < 0.22 and cfg.field_number > 1
    s = wf.run(sc, device="cpu").summary
    assert s["feed_ratio"] == pytest.approx(1.0, rel=1e-9) and s["n_landed"] > 50
    _check_dry_stream(cfg, s)
    assert s["fiber_diameter_um"] > 5 * s["fiber_diameter_median_um"]


def test_pcl_jet_scene_validates():
    cfg = JetConfig.from_scene(wf.load_scene("pcl-jet"))
    assert cfg.distance == pytest.approx(0.15) and cfg.voltage == pytest.approx(14e3)


def test_bundled_jetspin_pvp_is_step_independent():
    """jetspin-pvp (JETSPIN's example 3 in SI) with this project's free top, at the default and half the step: the per-step insertion check
    makes the flight time and the landing speed agree to 1 % (issue 24 item 1; with the once-a-frame check they
    followed the step: 5 / 11 / 22 beads on ps-jet); the landing is within the energy bounds (its start is at 2.0× the
    charge bound: it warns). The inserted beads, an integer the free top's chaotic start sets, scatter from member to
    member: over 8 members (jet.perturbation_amplitude_um 6-13; the jet is axisymmetric, so the phase only turns it)
    their means agree to 0.4 % at dt_safety 0.5 / 0.25 / 0.125 (119.9 / 120.4 / 120.4; plain kick 119.8 / 117.4 /
    118.2), a member's sd is 2-3 and its paired difference between two steps up to 6-7 (this member, amplitude
    10 µm: 118 / 122 / 121; plain kick 119 / 117 / 119); `python tools/jet_ensemble.py --scene jetspin-pvp --batch
    --vary jet.perturbation_amplitude_um=6,7,8,9,10,11,12,13 --set jet.top_closure=free`,
    docs/data/jetspin_pvp_free_kick_ensemble8_cpu_2026-12-25.jsonl. So one member is held to 8 beads (2.5 member
    sd), which the once-a-frame insertion (a count that halves with each doubling of the step) fails by far;
    jetspin-pvp as bundled (JETSPIN's closure) inserts 107 at all three (test_jetspin_closure_is_step_independent)."""
    sc = wf.load_scene("jetspin-pvp").with_overrides({"jet.top_closure": "free"})
    cfg = JetConfig.from_scene(sc)
    assert 1.9 < cfg.charge_ratio < 2.1
    a = wf.run(sc, device="cpu").summary
    b = wf.run(sc.with_overrides({"solver.dt_safety": 0.25}), device="cpu").summary
    assert b["steps"] > 1.8 * a["steps"]
    for k in ("flight_time_ms", "deposition_velocity_m_s"):
        assert a[k] == pytest.approx(b[k], rel=0.01), k
    assert abs(a["n_inserted"] - b["n_inserted"]) <= 8
    _check_energy(cfg, a)


def test_jetspin_closure_holds_ramps_and_releases(wp):
    """JETSPIN's top closure (jet.top_closure = "jetspin"): when the newest free bead is past 1.5 Δ a bead of
    fresh fluid π a₀² Δ is placed Δ below the nozzle and held (no forces, not moved); its charge is 0 while
    its neighbour is within 1.5 Δ, the full half-segment share beyond 2 Δ and linear in between; the nozzle
    carries a full bead ρ_q π a₀² Δ; at 2 Δ the bead is released with the segment below it stress-free."""
    from warpfiber.jet.engine import HELD_STATE

    D = 200e-6
    cfg = base_cfg(**{**PS, "insertion_check": "step", "charge_density": 14.7, "nozzle_radius": 50e-6,
                      "insert_length": D, "max_segment": 3.2e-3}, top_closure="jetspin")
    b = JetBatch([cfg], "cpu")
    noz = b.nozzle[0]
    for _ in range(2000):  # until the first held bead appears
        b.frame()
        if b.h["frozen"][0, int(b.n[0]) - 1] == HELD_STATE:
            break
    n = int(b.n[0])
    h = b.h
    assert h["frozen"][0, n - 1] == HELD_STATE
    assert noz[2] - h["x"][0, n - 1, 2] == pytest.approx(D, rel=1e-9)  # Δ below, off the axis by the perturbation
    assert np.hypot(*(h["x"][0, n - 1, :2] - noz[:2])) == pytest.approx(cfg.perturbation_amplitude, rel=1e-9)
    l_top = np.linalg.norm(h["x"][0, n - 1] - noz)
    assert h["vol"][0, n - 1] == pytest.approx(math.pi * 50e-6**2 * l_top, rel=1e-12)  # fresh fluid, π a₀² l
    assert np.linalg.norm(h["x"][0, n - 2] - noz) > 1.5 * D
    q_noz = b.d["q_noz"].numpy()[0]
    assert q_noz == pytest.approx(cfg.charge_density * math.pi * 50e-6**2 * D, rel=1e-12)
    held_x = h["x"][0, n - 1].copy()
    # the ramp, from the neighbour's distance d: q = share · clamp((d − 1.5Δ)/(0.5Δ), 0, 1)
    d_prev = np.linalg.norm(h["x"][0, n - 2] - noz)
    share = 0.5 * cfg.charge_density * (h["vol0"][0, n - 1] + h["vol0"][0, n - 2])
    q = b.d["q"].numpy()[0]
    assert q[n - 1] == pytest.approx(share * min(1.0, max(0.0, (d_prev - 1.5 * D) / (0.5 * D))), rel=1e-9, abs=1e-30)
    released = False
    for _ in range(2000):
        b.frame()
        if b.h["frozen"][0, n - 1] != HELD_STATE:
            released = True
            break
        np.testing.assert_array_equal(b.h["x"][0, n - 1], held_x)  # held: not moved
    assert released and b.h["frozen"][0, n - 1] == 0
    assert np.linalg.norm(b.h["x"][0, n - 2] - noz) >= 2.0 * D
    with pytest.raises(wf.BadInputError, match="top_closure") as e:
        wf.load_scene("jetspin-pvp").with_overrides({"jet.feed": "pump"})
    assert e.value.key == "jet.top_closure"


def test_jetspin_pvp_stream_agrees_with_jetspin():
    """jetspin-pvp with JETSPIN's closure and Coulomb regularisation (the bundled defaults) against JETSPIN v1.21
    run on example 3 (tools/jet_jetspin.py JETSPIN): the steady stream landing 22-32 ms after the start (19.83 m/s,
    radius 3.442 µm), the first arrival (10.33 ms) and the first landing speed (21.70 m/s) within issue 24's 10 %
    (measured +0.13 %, −2.3 %, +0.15 %, +0.15 %; docs/jet.md "JETSPIN run here")."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import jet_jetspin  # noqa: E402  (JETSPIN's numbers, kept once)

    sc = wf.load_scene("jetspin-pvp").with_overrides({"jet.collect_ms": 32.0})
    assert sc["jet"]["top_closure"] == "jetspin"
    res = wf.run(sc, device="cpu")
    t = res["jet/deposits/time_s"]
    m = (t >= 0.022) & (t < 0.032)
    assert m.sum() > 500
    v = np.linalg.norm(res["jet/deposits/velocity_m_s"], axis=1)[m].mean()
    r = res["jet/deposits/radius_m"][m].mean()
    ref = jet_jetspin.JETSPIN
    assert v == pytest.approx(ref["stream_speed_m_s"], rel=0.10)
    assert r * 1e6 == pytest.approx(ref["stream_radius_um"], rel=0.10)
    s = res.summary
    assert s["flight_time_ms"] == pytest.approx(ref["first_arrival_ms"], rel=0.10)
    assert s["deposition_velocity_m_s"] == pytest.approx(ref["first_speed_m_s"], rel=0.10)


def test_jetspin_closure_is_step_independent():
    """jetspin-pvp as bundled (JETSPIN's closure, its regularisation) at dt_safety 0.5 and 0.25 to its first
    landing: the closure's travel bound (warpfiber/jet/config.py CLOSURE_TRAVEL) resolves its events, so the
    first arrival, its speed and the inserted beads agree to issue 24 item 1's 1 % (measured 0.26 %, 0.15 %, 0;
    with the stiffness step alone the arrival moved 1.3 %)."""
    out = []
    for saf in (0.5, 0.25):
        sc = wf.load_scene("jetspin-pvp").with_overrides({"solver.dt_safety": saf})
        b = JetBatch([JetConfig.from_scene(sc)], "cpu")
        while b.logs[0].first_land is None:
            assert b.frame() and b.t[0] < 0.02
        lg = b.logs[0]
        out.append((lg.first_land["t"], float(np.linalg.norm(lg.landed_v[0])), lg.inserted, lg.steps))
    (t1, v1, n1, s1), (t2, v2, n2, s2) = out
    assert s2 > 1.8 * s1
    assert t1 == pytest.approx(t2, rel=0.01) and v1 == pytest.approx(v2, rel=0.01)
    assert abs(n1 - n2) <= 0.01 * n2


def test_jetspin_pvp_startup_follows_jetspin():
    """The start of jetspin-pvp against JETSPIN v1.21's own (tools/jet_jetspin.py JETSPIN_STARTUP): one free bead
    200 µm below the nozzle, pushed off mainly by the nozzle's charge (~60× the field's push there), passes 1.5 Δ,
    where the first new bead is held, at JETSPIN's 63.2 µs within 5 % with JETSPIN's regularisation (R + a)², a₀ the
    nozzle's radius (the bundled scene's jet.coulomb_softening_form = "linear"; measured +3.5 % at the default step);
    with this project's R² + a_i² it leaves a third too early (measured 43.6 µs): the start-up gap the first
    arrival inherited (docs/jet.md, "JETSPIN run here")."""
    from warpfiber.jet.engine import HELD_STATE

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import jet_jetspin  # noqa: E402

    ref = jet_jetspin.JETSPIN_STARTUP["first_insertion_us"]

    def first_hold_us(form):
        sc = wf.load_scene("jetspin-pvp").with_overrides({"jet.coulomb_softening_form": form})
        b = JetBatch([JetConfig.from_scene(sc)], "cpu")
        for _ in range(200):
            b.frame()
            n = int(b.n[0])
            if b.h["frozen"][0, n - 1] == HELD_STATE:
                return float(b.t[0]) * 1e6
        raise AssertionError("no bead held in 200 frames")

    assert wf.load_scene("jetspin-pvp")["jet"]["coulomb_softening_form"] == "linear"
    assert first_hold_us("linear") == pytest.approx(ref, rel=0.05)
    assert first_hold_us("quadratic") < 0.8 * ref


def test_drawn_rate_is_set_by_the_nozzle_charge_in_the_uniform_field():
    """What sets a drawn feed's rate Q (issue 24 item 5; tools/drawn_rate.py, docs/jet.md "What sets the drawn
    rate"): on jetspin-pvp (JETSPIN's closure) the nozzle's full bead charge pushes the new bead off ~18× harder at
    2 Δ than the uniform field V₀/H pulls it, so doubling V₀ hardly moves Q (measured +2.3 %) while doubling ρ_q,
    which scales the push by 4, more than doubles it (×2.11). With the hyperboloidal needle's field (tip radius
    a₀) the pull at the top exceeds the push and Q follows the voltage (×1.45 for 2× V₀). Q is the drawn fluid's
    slope over 1-3 ms (already steady: 48.5 against 47.9 mL/h over 4-12 ms)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import drawn_rate  # noqa: E402

    base = wf.load_scene("jetspin-pvp").with_overrides({"jet.charge_check": "warn", "jet.collect_ms": 3.0})

    def q(**ov):
        r = drawn_rate.drawn_rate(base.with_overrides({f"jet.{k}": v for k, v in ov.items()}), 3e-3, (1e-3, 3e-3))
        assert r["error"] == ""
        return r["Q_m3_s"], r["push_over_pull"]

    q0, ratio0 = q()
    assert ratio0 > 10.0  # the push dominates the start of every bead
    assert q(voltage_kV=18.0)[0] / q0 < 1.1
    assert q(charge_density_C_L=2 * 0.0146768)[0] / q0 > 1.8
    qn, ration = q(needle_radius_um=50.0)
    assert ration < 1.0  # the needle's field at the top outpulls the push
    assert q(needle_radius_um=50.0, voltage_kV=18.0)[0] / qn > 1.3


def test_perturbation_phase_rotates_the_jet_about_its_axis():
    """The field (uniform or the needle's), gravity, the nozzle and the Coulomb sum are symmetric about the nozzle
    axis; only the nozzle perturbation breaks the symmetry. So a jet whose perturbation starts at phase φ
    (jet.perturbation_phase_deg) is the phase-0 jet turned by φ about the axis, bead for bead, until chaos has
    amplified round-off (tools/jet_ensemble.py samples that chaos with such members). Checked on ps-jet (needle
    field, pump) over its first 60 frames (0.26 ms), to 1e-9 of the nozzle's height (measured 6e-17 m)."""
    def beads(phase):
        sc = wf.load_scene("ps-jet").with_overrides({"jet.perturbation_phase_deg": phase})
        cfg = JetConfig.from_scene(sc)
        b = JetBatch([cfg], "cpu")
        for _ in range(60):
            b.frame()
        n = int(b.n[0])
        return b.d["x"].numpy()[0, :n].copy(), float(b.t[0]), cfg.distance

    x0, t0, h = beads(0.0)
    x1, t1, _ = beads(90.0)
    assert t1 == pytest.approx(t0, rel=1e-12) and len(x1) == len(x0) > 5
    turned = np.c_[-x0[:, 1], x0[:, 0], x0[:, 2]]  # x0 turned by +90° about z
    assert np.abs(x1 - turned).max() < 1e-9 * h
    assert np.abs(x1 - x0).max() > 1e-5  # m: and the two differ (measured 60 µm): the phase did act


_JETSPIN_INPUT = """ system 3
 timestep 1.d-8                             !s
 print time 1.d-2                           !s
 final time 0.5d0
 print xyz 1.d-4                            !s
 print xyz maxnumber 400
 print list t x vn vc yz n angl lp rc
 points 1
 initial length 0.02                         !cm
 collector distance 16.d0                    !cm

 Finish
"""

_JETSPIN_LOG = """Start simulation
#********* ******************* ******************* *******************
#    nstep               t (s)              x (cm)       vn  (cm s^-1)       vc  (cm s^-1)             yz (cm)                   n          rc (cm)       mfc (g s^-1)
#********* ******************* ******************* *******************
         0     0.000000000        0.2000000000E-01     0.000000000         0.000000000         0.000000000         1.000000000         0.000000000     0.0
    980000    0.9800000000E-02     15.70000000         220.0               0.000000000         1.0                 119.0               0.000000000     0.0
    990000    0.9900000000E-02     15.90000000         220.0               0.000000000         1.0                 120.0               0.000000000     0.0
   1000000    0.1000000000E-01     16.00000000         220.0               0.000000000         1.1                 121.0               0.000000000     0.0
   1010000    0.1010000000E-01     16.00000000         220.0               2300.000000         1.1                 134.0               0.0009          1.0
   2200000    0.2200000000E-01     16.00000000         221.0               2000.000000         4.5                 150.0               0.0004          1.0
   2300000    0.2300000000E-01     16.00000000         221.0               2300.000000         4.4                 149.0               0.0002          3.0
   3200000    0.3200000000E-01     16.00000000         221.0               9000.000000         4.4                 149.0               0.0100          1.0
"""


def test_jetspin_peer_writes_its_input_and_reads_its_log(tmp_path):
    """tools/jetspin_peer.py, which runs JETSPIN beside warpfiber: the input keeps every directive but the ones
    set (resolution replaces points, which JETSPIN refuses beside it; comments kept), and the log's table gives
    the first arrival (the leading bead reaching the collector, at the speed it came with: JETSPIN's printed x
    stops there, and removes the bead later), the first removal and the stream's mass-flux-weighted means over
    the window [22, 32) ms (the 32 ms row is outside it)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import jetspin_peer as jp  # noqa: E402

    peer = tmp_path / "jetspin"
    (peer / "examples" / "input-3").mkdir(parents=True)
    (peer / "examples" / "input-3" / "input.dat").write_text(_JETSPIN_INPUT)
    text = jp.example_input(peer, 50.0, 26.0)
    lines = {ln.split("!")[0].strip() for ln in text.splitlines()}
    assert {"final time 0.026", "print time 0.0001", "print xyz 0.026", "print xyz maxnumber 400",
            "resolution 0.005", "initial length 0.02", "system 3", "timestep 1.d-8"} <= lines
    assert "points 1" not in lines and f"print list {jp.PRINT_LIST}" in lines
    assert "print time 0.0001                           !s" in text  # the comment stays
    assert text.rstrip().endswith("Finish")
    timing = jp.example_input(peer, None, 12.0, None)  # only the end time changes
    assert timing == _JETSPIN_INPUT.replace("final time 0.5d0", "final time 0.012")

    cols = jp.parse_log(_JETSPIN_LOG)
    assert list(cols) == ["nstep", "t", "x", "vn", "vc", "yz", "n", "rc", "mfc"] and len(cols["t"]) == 8
    s = jp.summarize(cols, 16.0, (22.0, 32.0))
    # the leading bead at 15.9 cm, 20 m/s, 0.1 mm short: at the collector 0.05 ms later; removed at 10.1 ms
    assert s["first_arrival_ms"] == pytest.approx(9.95) and s["first_removal_ms"] == pytest.approx(10.1)
    assert s["first_speed_m_s"] == pytest.approx(23.0)
    assert s["stream_speed_m_s"] == pytest.approx((20.0 + 3 * 23.0) / 4)  # weighted by mfc 1 : 3
    assert s["stream_radius_um"] == pytest.approx((4.0 + 3 * 2.0) / 4)
    assert s["stream_prints"] == 2 and s["n_beads_max"] == 150
    with pytest.raises(jp.PeerError, match="no table"):
        jp.parse_log("a log that stopped before its table\n")


def test_bundled_pcl_jet():
    """pcl-jet as bundled (Table 3.1 at the charge of a 10 m/s landing, 35 µm start, 600 µm insertion): it
    creeps out of the needle (Π_field 0.05) and lands; the same physics checks as ps-jet."""
    sc = wf.load_scene("pcl-jet")
    cfg = JetConfig.from_scene(sc)
    s = wf.run(sc, device="cpu").summary
    assert s["feed_ratio"] == pytest.approx(1.0, rel=1e-9) and s["n_landed"] > 20
    _check_energy(cfg, s)
    _check_dry_stream(cfg, s)
    assert s["envelope_diameter_cm"] > 2e2 * 10e-6  # wider than the nozzle perturbation


def test_bundled_ps_process_small(tmp_path):
    """The jet's landed stream, dry, becomes the mat's fibre diameter and its speed the mat's; the result
    holds both."""
    sc = wf.load_scene("ps-process").with_overrides({
        "jet.insert_length_um": 200.0, "jet.max_segment_um": 8000.0, "domain.size_um": [60.0, 60.0],
        "fibers.basis_weight_gsm": 1.0})
    res = wf.run(sc, device="cpu")
    s = res.summary
    assert s["kind"] == "process"
    assert s["mat_fiber_diameter_um"] == pytest.approx(s["fiber_diameter_dry_median_um"])
    assert s["mat_velocity_m_s"] == pytest.approx(s["deposition_velocity_median_m_s"])
    assert sc["jet"]["concentration_wt"] <= s["polymer_fraction_median"] <= sc["jet"]["solid_fraction"]
    # the deposited beads have the jet's dry radius
    assert np.allclose(res["beads/radius_m"], 0.5e-6 * s["fiber_diameter_dry_median_um"])
    assert 0 < s["svf"] < 1 and s["max_overlap_frac"] < 0.05
    assert "jet/deposits/time_s" in res.arrays
    res.save(tmp_path / "p.h5")
    back = wf.load_result(tmp_path / "p.h5")
    assert back.summary["flight_time_ms"] == pytest.approx(s["flight_time_ms"])
    # fiber_diameter_* are the jet's (its leading bead lands wet and fat); the mat's keep a mat_ prefix, and
    # filtration and analysis of the result take the mat's fibres, not the jet's bead
    assert s["fiber_diameter_um"] > 5 * s["mat_fiber_diameter_um"]
    assert s["mat_fiber_diameter_rms_um"] == pytest.approx(s["mat_fiber_diameter_um"])
    assert s["mat_fiber_diameter_distribution"] == "monodisperse" and "fiber_diameter_rms_um" not in s
    from warpfiber.cli import main
    from warpfiber.filtration import media_from_result
    assert media_from_result(back).fiber_diameter == pytest.approx(1e-6 * s["mat_fiber_diameter_um"])
    assert main(["filter", str(tmp_path / "p.h5"), "--json"]) == 0


def test_bundled_ps_cone_process_small():
    """ps-cone-process: the mat is made of the jet's stream above the collector (the probe plane's means),
    not its leading bead; with jet_output = "stream", of the landed beads' medians."""
    small = {"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0, "jet.collect_ms": 0.5,
             "domain.size_um": [60.0, 60.0], "fibers.basis_weight_gsm": 1.0}
    sc = wf.load_scene("ps-cone-process").with_overrides(small)
    s = wf.run(sc, device="cpu").summary
    assert s["mat_fiber_diameter_um"] == pytest.approx(s["probe_diameter_dry_um"])
    assert s["probe_diameter_dry_um"] < s["probe_diameter_um"]
    assert s["mat_velocity_m_s"] == pytest.approx(s["probe_speed_m_s"])
    assert s["fiber_diameter_um"] > 5 * s["mat_fiber_diameter_um"]  # the leading bead is the fat start
    assert 0 < s["svf"] < 1 and s["max_overlap_frac"] < 0.05
    s = wf.run(sc.with_overrides({"process.jet_output": "stream"}), device="cpu").summary
    assert s["mat_fiber_diameter_um"] == pytest.approx(s["fiber_diameter_dry_median_um"])
    assert s["mat_velocity_m_s"] == pytest.approx(s["deposition_velocity_median_m_s"])
    with pytest.raises(wf.BadInputError, match="collect_ms") as e:
        wf.load_scene("ps-cone-process").with_overrides({"jet.collect_ms": 0.0})
    assert e.value.key in ("process.jet_output", "jet.probe_height_mm")


def test_a_process_without_a_probe_plane_cannot_take_its_stream():
    with pytest.raises(wf.BadInputError, match="probe_height_mm") as e:
        wf.load_scene("ps-cone-process").with_overrides({"jet.probe_height_mm": 0.0})
    assert e.value.key == "process.jet_output"


def test_process_mat_errors_name_the_jet():
    """A mat that cannot take the jet's numbers says so, naming the key and the jet's values."""
    sc = wf.load_scene("ps-process").with_overrides({
        "jet.insert_length_um": 200.0, "jet.max_segment_um": 8000.0, "domain.size_um": [12.0, 12.0],
        "fibers.diameter_um": 1.0})  # passes at load (8 × 1 µm); the jet's ~2 µm stream does not fit
    with pytest.raises(wf.BadInputError, match="jet's fibre diameter"):
        wf.run(sc, device="cpu")


def test_a_failing_jet_stops_alone_in_a_batch_that_does_not_fail_fast():
    """JetBatch(fail_fast=False), a sweep's batch: the jet pushed past the nozzle stops with its error in
    JetLog.error, the other lands as it does alone (within 5 %: a batch shares its frame length, hence
    its insertion times); the default raises."""
    bad, good = base_cfg(**PS, gravity=-1e7), base_cfg(**PS)
    b = JetBatch([bad, good], "cpu", fail_fast=False)
    b.run()
    assert "past the nozzle" in b.logs[0].error and b.logs[0].first_land is None
    assert b.logs[1].error == "" and b.logs[1].first_land is not None
    alone = JetBatch([good], "cpu")
    alone.run()
    assert b.logs[1].first_land["t"] == pytest.approx(alone.logs[0].first_land["t"], rel=0.05)
    with pytest.raises(wf.SimulationError, match="past the nozzle"):
        JetBatch([bad, good], "cpu").run()


def test_bead_pushed_past_the_nozzle_is_an_error():
    """A body force pointing up (a stand-in for any push back towards the needle) drives the jet past
    the nozzle: a clear error, not a jet silently flying into the needle."""
    cfg = base_cfg(**PS, gravity=-1e7)
    b = JetBatch([cfg], "cpu")
    with pytest.raises(wf.SimulationError, match="past the nozzle.*bead .* of .*831× the charge per length.*nozzle_radius_um"):
        for _ in range(5000):
            b.frame()
    # a jet within the charge bound is told about refinement instead of its charge
    low = base_cfg(**{**PS, "charge_density": 1.0}, gravity=-1e7)
    assert low.charge_ratio < 1.0
    b = JetBatch([low], "cpu")
    with pytest.raises(wf.SimulationError, match="past the nozzle.*top was pushed back.*within the bound.*needle_radius_um"):
        for _ in range(5000):
            b.frame()


def test_a_result_stored_before_the_charge_check_still_loads(tmp_path):
    """A result whose stored jet scene predates jet.charge_check (Yarin's 1 C/L from 150 µm, 831× the bound)
    loads, its scene read back with charge_check = "warn"; the same text as a new scene is refused."""
    import h5py

    old = wf.load_scene("ps-jet").to_toml().replace('charge_check = "error"\n', "")
    old = old.replace("charge_density_C_L = 0.0193", "charge_density_C_L = 1.0").replace(
        "nozzle_radius_um = 30.0", "nozzle_radius_um = 150.0")
    assert "charge_check" not in old
    with pytest.raises(wf.BadInputError, match="831×"):
        wf.Scene.from_toml(old)
    assert wf.Scene.from_toml(old, stored=True)["jet"]["charge_check"] == "warn"
    res = wf.run(wf.load_scene("jetspin-pvp").with_overrides({"jet.collect_ms": 0.0}), device="cpu")
    path = tmp_path / "old.h5"
    res.save(path)
    with h5py.File(path, "r+") as f:
        f["scene"].attrs["toml"] = old
    back = wf.load_result(path)
    assert back.scene["jet"]["charge_density_C_L"] == 1.0 and back.summary["flight_time_ms"] == res.summary["flight_time_ms"]


def test_a_stream_of_fragments_is_flagged():
    """fragment_fraction: the share of landed beads thinner than 0.1 × the mass-flux radius √(Q/(π v)) of the
    fluid the jet took off the nozzle; above 20 % a run warns, and a process refuses to build a mat of them."""
    from warpfiber.jet import JetLog, fragment_warning
    from warpfiber.process import jet_landing

    cfg = base_cfg(**PS)
    Q, v = 1e-10, 20.0
    a_flux = math.sqrt(Q / (math.pi * v))
    lg = JetLog(t=1e-3, fed_volume=Q * 1e-3, initial_volume=0.0, first_land={"t": 1e-4, "speed": v, "radius": 1e-5,
                                                                          "cp": 0.25, "x": np.zeros(2)})
    radii = [0.8 * a_flux] * 6 + [0.01 * a_flux] * 4  # 40 % fragments
    for r in radii:
        lg.landed_t.append(5e-4), lg.landed_x.append(np.zeros(2)), lg.landed_v.append(np.array([0.0, 0.0, -v]))
        lg.landed_a.append(r), lg.landed_cp.append(0.25), lg.landed_id.append(1)
    s = jet_summary(cfg, lg, 10)
    assert s["stream_flux_radius_um"] == pytest.approx(1e6 * a_flux, rel=1e-12)
    assert s["fragment_fraction"] == pytest.approx(0.4)
    assert "40 % of the 10 landed beads are fragments" in fragment_warning(s)
    sc = wf.load_scene("ps-process")
    jet_landing(sc, s)  # 40 %: warned about, still a stream
    lg.landed_a[:6] = [0.01 * a_flux] * 6
    s = jet_summary(cfg, lg, 10)
    assert s["fragment_fraction"] == 1.0
    with pytest.raises(wf.SimulationError, match="no mat of fragments"):
        jet_landing(sc, s)
    lg.landed_a[:] = [0.8 * a_flux] * 10
    assert fragment_warning(jet_summary(cfg, lg, 10)) == ""


def test_what_was_thrown_above_the_nozzle_is_named():
    """The error tells a whipping loop far from the axis (fragments: make dry threads elastic) from the
    jet's top pushed back (coarsen, hold the top), and says where the bead was."""
    cfg = base_cfg(**{**PS, "charge_density": 1.0, "initial_length": 2e-3})
    b = JetBatch([cfg], "cpu")
    n = int(b.n[0])
    assert n == 20
    b.h["x"][0, 0] = [0.04, 0.0, cfg.distance + 1e-3]  # the leading bead, 4 cm off axis
    msg = b.thrown_up_message(0)
    assert "bead 0 of 20, 4 cm from the nozzle axis" in msg and "solid_modulus_Pa" in msg
    b.h["x"][0, 0] = [0.0, 0.0, 0.05]
    b.h["x"][0, n - 1] = [1e-5, 0.0, cfg.distance + 1e-3]  # the top bead, next to the nozzle
    msg = b.thrown_up_message(0)
    assert f"bead {n - 1} of 20" in msg and "top was pushed back" in msg and "needle_radius_um" in msg


def test_insertion_checked_every_step_holds_the_jet(wp):
    """jet.insertion_check = "step": the device stops a jet in the step its newest bead passes the
    insertion length (kernels/jet.py hold_for_insertion), so the host's insertion comes at most one
    step late, however long the frame; "frame" keeps today's once-a-frame check."""
    from warpfiber.kernels.jet import hold_for_insertion

    for check, held in (("step", True), ("frame", False)):
        cfg = base_cfg(insertion=True, insertion_check=check, insert_length=1e-3)
        b = JetBatch([cfg, cfg], "cpu")
        n = int(b.n[0])
        x = b.h["x"]
        x[0, n - 1] = b.nozzle[0] - [0.0, 0.0, 1.5e-3]  # jet 0: past its insertion length
        x[1, n - 1] = b.nozzle[1] - [0.0, 0.0, 0.5e-3]  # jet 1: not yet
        b.upload()
        wp.launch(hold_for_insertion, 2, inputs=[b.d["x"], b.d["n"], b.params, b.d["frozen"]], device="cpu")
        got = b.d["n"].numpy()
        assert got[1] == b.n[1] and bool(got[0] == 0) is held
        # a held jet's clock stands still for the rest of the frame; the other's runs
        if held:
            t0 = b.d["t"].numpy().copy()
            wp.launch(clock, 2, inputs=[b.d["t"], b.d["dt"], b.d["n"]], outputs=[b.d["dt_kick"]], device="cpu")
            t1 = b.d["t"].numpy()
            assert t1[0] == t0[0] and (t1[1] > t0[1] or b.dt[1] == 0)


# -- drying without a switch: the entangled rheology and the viscous bending of a thread (issue 24, item 4) ---
def _bending_R(x, v, B, nozzle):
    """NumPy reference of the viscous bending dissipation R = Σ_k ½ B_k l̄_k |K_k|² (W) of a chain ``x``
    ((n, 3) m, leading bead first, the nozzle above the last), velocities ``v`` ((n, 3) m/s), per
    segment bending viscosity ``B`` ((n,) N·m²·s): K the rate of (t_k − t_{k−1})/l̄ less the part the
    edges' mean rotation ω̄ gives (kernels/jet.py bending_rate)."""
    X = np.vstack([x, nozzle])
    V = np.vstack([v, np.zeros(3)])
    e, ed = np.diff(X, axis=0), np.diff(V, axis=0)
    l = np.linalg.norm(e, axis=1)
    t = e / l[:, None]
    td = (ed - t * np.sum(t * ed, axis=1)[:, None]) / l[:, None]
    om = np.cross(t, ed) / l[:, None]
    R = 0.0
    for k in range(1, len(x)):
        lb = 0.5 * (l[k - 1] + l[k])
        kap = (t[k] - t[k - 1]) / lb
        K = (td[k] - td[k - 1]) / lb - np.cross(0.5 * (om[k - 1] + om[k]), kap)
        R += 0.5 * 0.5 * (B[k - 1] + B[k]) * lb * K @ K
    return R


def _bending_forces(wp, x, v, vol, G, theta, frozen, nozzle):
    from warpfiber.kernels.jet import viscous_bending_force

    @wp.kernel
    def forces(x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d),
               frozen: wp.array2d(dtype=wp.int32), vol: wp.array2d(dtype=wp.float64), G: wp.array2d(dtype=wp.float64),
               theta: wp.array2d(dtype=wp.float64), nozzle: wp.vec3d, f: wp.array2d(dtype=wp.vec3d)):
        j, i = wp.tid()
        f[j, i] = viscous_bending_force(x, v, frozen, vol, G, theta, j, i, x.shape[1], nozzle)

    n = len(x)
    arr = lambda a, t: wp.array(np.ascontiguousarray(a)[None], dtype=t, device="cpu")  # noqa: E731
    f = wp.zeros((1, n), dtype=wp.vec3d, device="cpu")
    wp.launch(forces, (1, n), inputs=[arr(x, wp.vec3d), arr(v, wp.vec3d), arr(frozen.astype(np.int32), wp.int32), arr(vol, wp.float64), arr(G, wp.float64),
                                      arr(theta, wp.float64), wp.vec3d(*nozzle)], outputs=[f], device="cpu")
    return f.numpy()[0]


def test_viscous_bending_force_is_minus_the_gradient_of_its_dissipation(wp):
    """On a random 3-D chain with random velocities (a frozen leading bead among them): the kernel's force
    is −∂R/∂ẋ of the NumPy dissipation (R is quadratic in ẋ, so central differences are exact to
    round-off), Σ f·ẋ = −2R < 0, a uniform velocity feels nothing, and a planar bent chain spinning
    about its plane's normal (turning as a whole, not bending) feels nothing."""
    rng = np.random.default_rng(3)
    n, l = 9, 1e-4
    steps = rng.normal(size=(n, 3)) * 0.4 + [0.0, 0.0, 1.0]
    nozzle = np.array([0.0, 0.0, 0.02])
    X = nozzle - np.cumsum((steps / np.linalg.norm(steps, axis=1)[:, None] * l)[::-1], axis=0)[::-1]
    vol = rng.uniform(0.5, 2.0, n) * math.pi * (5e-6) ** 2 * l
    G, theta = rng.uniform(1e3, 1e5, n), rng.uniform(1e-4, 1e-2, n)
    ls = np.linalg.norm(np.diff(np.vstack([X, nozzle]), axis=0), axis=1)
    B = 3.0 * G * theta * (vol / ls) ** 2 / (4.0 * math.pi)
    frozen = np.zeros(n, int)
    frozen[0] = 2
    v = rng.normal(size=(n, 3))
    v[0] = 0.0  # a landed bead does not move
    f = _bending_forces(wp, X, v, vol, G, theta, frozen, nozzle)
    scale = np.abs(f).max()
    assert scale > 0
    h = 1e-3
    for i in range(1, n):
        for c in range(3):
            vp, vm = v.copy(), v.copy()
            vp[i, c] += h
            vm[i, c] -= h
            grad = (_bending_R(X, vp, B, nozzle) - _bending_R(X, vm, B, nozzle)) / (2 * h)
            assert -grad == pytest.approx(f[i, c], abs=1e-9 * scale)
    R = _bending_R(X, v, B, nozzle)
    assert R > 0 and float(np.sum(f * v)) == pytest.approx(-2.0 * R, rel=1e-9)
    # all beads at one velocity: only the top segment (to the fixed nozzle) changes, so every bead whose
    # three joints lie below it (i ≤ n − 3) feels nothing, and the top beads do
    free = _bending_forces(wp, X, np.tile([0.3, -0.2, 0.5], (n, 1)), vol, G, theta, np.zeros(n, int), nozzle)
    assert np.abs(free[:n - 2]).max() < 1e-12 * np.abs(free[n - 2:]).max()
    # a planar arc (in xz) turning about y at Ω: v = Ω ŷ × (x − nozzle), the nozzle on the axis
    ang = np.linspace(0.2, 1.4, n)
    arc = nozzle + 1e-3 * np.c_[np.cos(ang) - math.cos(1.6), np.zeros(n), -(np.sin(ang) - math.sin(1.6))]
    spin = np.cross([0.0, 50.0, 0.0], arc - nozzle)
    f_spin = _bending_forces(wp, arc, spin, vol, G, theta, np.zeros(n, int), nozzle)
    f_bend = _bending_forces(wp, arc, rng.normal(size=(n, 3)) * np.abs(spin).max(), vol, G, theta,
                             np.zeros(n, int), nozzle)
    assert np.abs(f_spin).max() < 1e-9 * np.abs(f_bend).max()


@pytest.mark.parametrize("integrator", ["rk4", "symplectic"])
def test_viscous_bending_decays_a_transverse_mode_at_the_closed_form_rate(integrator):
    """A straight thread hinged at both ends (the nozzle above, a landed bead below), no other force,
    given the transverse velocity U sin(mπs/L) of mode m: the velocity decays as e^{−λt} with the
    chain's λ = 16 B sin⁴(mπ/2N)/(m_b l³) (B = 3 μ π a⁴/4, bead mass m_b = ρ π a² l), which is the
    continuous thread's 3 μ a² k⁴/(4 ρ) (k = mπ/L) times (sin(kl/2)/(kl/2))⁴ → 1 for kl → 0."""
    N, L, mode = 24, 2.4e-3, 2
    cfg = base_cfg(integrator=integrator, charge_density=0.0, initial_length=L, insert_length=L / N,
                   viscous_bending=True, viscosity=6.0, relaxation_time=1e-3)
    b = JetBatch([cfg], "cpu")
    assert int(b.n[0]) == N
    l, a = L / N, cfg.nozzle_radius
    s = np.arange(N) * l  # bead i is i·l above the landed leading bead; the nozzle is s = L
    U = 1e-4
    shape = np.sin(mode * math.pi * s / L)
    b.h["frozen"][0, 0] = 2
    b.h["v"][0, :N] = 0.0
    b.h["v"][0, :N, 0] = U * shape
    b.upload()
    B = 3.0 * cfg.viscosity * math.pi * a**4 / 4.0
    lam = 16.0 * B * math.sin(mode * math.pi / (2 * N)) ** 4 / (cfg.density * math.pi * a**2 * l * l**3)
    k = mode * math.pi / L
    lam_cont = 3.0 * cfg.viscosity * a**2 * k**4 / (4.0 * cfg.density)
    assert lam == pytest.approx(lam_cont * (math.sin(k * l / 2) / (k * l / 2)) ** 4, rel=1e-12)
    t_end = 1.0 / lam
    run_fixed(b, t_end / 2000, t_end, chunk=500)
    got = b.d["v"].numpy()[0, :N, 0] @ shape / (shape @ shape) / U
    assert got == pytest.approx(math.exp(-1.0), rel=1e-3)  # backward Euler at λh = 5e-4: (1 + λh)^-2000


def test_entangled_rheology_follows_its_power_law(wp):
    """jet.rheology = "entangled": evaporation to c_p gives μ = μ₀ (c_p/c_p0)^n, θ = θ₀ c_p/c_p0 and
    G = μ/θ (continuous: no step at solid_fraction without a solid modulus), and viscosity_reference_wt
    applies the same law, so evaporating from c_p0 reaches the solution made at the higher c_p."""
    for rheo, n_exp in (("entangled", 3.75), ("entangled", 3.4), ("yarin", 0.0)):
        cfg = base_cfg(evaporation=True, vapor_excess=0.5, rheology=rheo, viscosity_exponent=n_exp or 3.75)
        b = JetBatch([cfg], "cpu")
        v0 = b.h["vol0"][0, 0]
        for cp in (0.3, 0.6, 0.9):
            b.h["vol"][0, 0] = v0 * cfg.cp0 / cp * (1 + 1e-9)
            b.h["v"][0, 0] = [0.0, 0.0, -1e-12]  # barely evaporating this step
            b.upload()
            b.d["dt"].assign(np.array([1e-12]))
            d = b.d
            wp.launch(evaporate, (1, b.C), inputs=[d["dt"], d["n"], b.params, d["x"], d["v"], d["vol0"]],
                      outputs=[d["vol"], d["G"], d["theta"]], device="cpu")
            th = cfg.relaxation_time * cp / cfg.cp0
            mu = cfg.viscosity * float(cfg.viscosity_ratio(cp))
            if rheo == "entangled":
                assert mu == pytest.approx(cfg.viscosity * (cp / cfg.cp0) ** n_exp, rel=1e-12)
            assert d["theta"].numpy()[0, 0] == pytest.approx(th, rel=1e-6)
            assert d["G"].numpy()[0, 0] == pytest.approx(mu / th, rel=1e-6)
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.rheology": "entangled", "jet.viscosity_reference_wt": 0.25})
    at = lambda c: JetConfig.from_scene(sc.with_overrides({"jet.concentration_wt": c}))  # noqa: E731
    lo, hi = at(0.20), at(0.30)
    assert lo.viscosity * float(lo.viscosity_ratio(0.30)) == pytest.approx(hi.viscosity, rel=1e-12)
    assert hi.viscosity / lo.viscosity == pytest.approx(1.5**3.75, rel=1e-12)


def test_viscous_bending_step_is_backward_euler_at_any_step(wp):
    """The engine's bending step (kernels/jet.py bending_assemble + bending_solve, a block-pentadiagonal
    solve per jet) gives M (v⁺ − v) = h f(v⁺), f the explicit law (viscous_bending_force), to round-off,
    on a curved 3-D jet with a landed bead, at steps of 2e-4 to 2e3 times the shortest bending mode's
    1/λ; the kinetic energy never grows, and landed beads keep their velocity."""
    from warpfiber.kernels.jet import bending_assemble, bending_solve

    N = 16
    cfg = base_cfg(charge_density=0.0, initial_length=1.6e-3, insert_length=1e-4, viscous_bending=True,
                   viscosity=50.0, relaxation_time=1e-3, nozzle_radius=2e-5)
    rng = np.random.default_rng(5)
    for h in (1e-10, 1e-7, 1e-3):
        b = JetBatch([cfg], "cpu")
        n = int(b.n[0])
        assert n == N
        steps = rng.normal(size=(n, 3)) * 0.5 + [0.0, 0.0, 1.0]
        steps = steps / np.linalg.norm(steps, axis=1)[:, None] * 1e-4
        b.h["x"][0, :n] = b.nozzle[0] - np.cumsum(steps[::-1], axis=0)[::-1]
        b.h["v"][0, :n] = rng.normal(size=(n, 3))
        b.h["frozen"][0, 0] = 2
        b.upload()
        d = b.d
        v0 = d["v"].numpy()[0, :n].copy()
        m = d["m"].numpy()[0, :n]
        d["dt"].assign(np.array([h]))
        wp.launch(bending_assemble, (1, b.C), inputs=[d["dt"], d["n"], b.params, d["x"], d["v"], d["m"], d["frozen"],
                                                      d["vol"], d["G"], d["theta"]],
                  outputs=[d["bend_D"], d["bend_U1"], d["bend_U2"], d["bend_rhs"]], device="cpu")
        wp.launch(bending_solve, 1, inputs=[d["n"], b.params, d["frozen"], d["bend_D"], d["bend_U1"], d["bend_U2"],
                                            d["bend_rhs"]], outputs=[d["v"]], device="cpu")
        v1 = d["v"].numpy()[0, :n]
        f1 = _bending_forces(wp, b.h["x"][0, :n], v1, b.h["vol"][0, :n], b.h["G"][0, :n], b.h["theta"][0, :n],
                             b.h["frozen"][0, :n], b.nozzle[0])
        assert np.array_equal(v1[0], v0[0])  # the landed bead is not touched
        lhs = m[1:, None] * (v1[1:] - v0[1:])
        assert np.abs(lhs - h * f1[1:]).max() < 1e-9 * np.abs(m[1:, None] * v0[1:]).max()
        assert np.sum(m[1:, None] * v1[1:] ** 2) < np.sum(m[1:, None] * v0[1:] ** 2)


@pytest.mark.parametrize("lengths", [(16,), (15, 9, 2)])
def test_viscous_bending_pcr_solves_the_sweeps_system(lengths):
    """The GPU's bending solve (parallel cyclic reduction over bead pairs: kernels/jet.py bending_pack,
    kernels/chain_pcr.py pcr_level, bending_pcr_finish) gives the serial sweep's v⁺ to round-off, on curved
    3-D jets of even and odd lengths in one batch (rows of different lengths: the pairs past a jet's end and
    an odd jet's dummy bead), with a landed bead left as it is, at a small step and at a large one (where
    the couplings dominate the mass matrix)."""
    cfgs = [base_cfg(charge_density=0.0, initial_length=n * 1e-4, insert_length=1e-4, viscous_bending=True,
                     viscosity=50.0, relaxation_time=1e-3, nozzle_radius=2e-5) for n in lengths]
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from gpu_bend import bending_solves

    for h in (1e-7, 1e-3):
        v0, got = bending_solves(cfgs, "cpu", h)
        scale = np.abs(v0).max()
        assert np.abs(got["pcr"] - got["sweep"]).max() < 1e-11 * scale
        assert np.abs(got["sweep"] - v0).max() > 1e-3 * scale  # the solve changed something to compare
        assert np.array_equal(got["pcr"][0, 0], v0[0, 0])  # the landed bead
    with pytest.raises(ValueError, match="bending_solver"):
        JetBatch(cfgs, "cpu", bending_solver="lu")


def _cone_tip_at(t_end, stiffness_hold=True, **over):
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.viscous_bending": True, "jet.insert_length_um": 100.0}
                                                      | over)
    b = JetBatch([JetConfig.from_scene(sc)], "cpu")
    b.stiffness_hold = stiffness_hold
    b.run_until(t_end)
    return b


def test_viscous_bending_runs_the_cone_jets_bunched_top_at_the_default_step():
    """ps-cone-jet with viscous bending at 100 µm insertion: at 0.15 ms the top's fresh, thin jet runs into the
    thick start-up column and bunches (segments of 6-20 µm whose ends move their own length in one step). The
    bending solve holds each joint's geometry at the step's start, so the step is held to a fifth of a
    segment's length over its ends' speed difference (config.BENDING_GEOMETRY). With it the default step runs
    the first millisecond, and its tip agrees with a 5× finer step within 1 % of its travel; without it
    (BENDING_GEOMETRY = inf, as before 2026-12-24) and without the stiffness check of every step (2026-12-25,
    kernels/jet.py hold_for_stiffness) the top is thrown back past the nozzle at ~0.14 ms; the stiffness check alone
    also runs it (the bunched segments are the stiff ones)."""
    import warpfiber.jet.config as jc

    ref = _cone_tip_at(1e-3, **{"solver.dt_safety": 0.1})
    got = _cone_tip_at(1e-3)
    travel = ref.nozzle[0, 2] - ref.h["x"][0, 0, 2]
    assert travel > 1e-2  # the tip left the needle's region: 1.26 cm in 1 ms
    assert abs(got.h["x"][0, 0, 2] - ref.h["x"][0, 0, 2]) < 0.01 * travel
    assert got.logs[0].steps < 0.5 * ref.logs[0].steps  # and the default is the cheaper step
    old = jc.BENDING_GEOMETRY
    try:
        jc.BENDING_GEOMETRY = math.inf
        with pytest.raises(wf.SimulationError, match="pushed back up past the nozzle"):
            _cone_tip_at(1e-3, stiffness_hold=False)
        alone = _cone_tip_at(1e-3)
        assert alone.logs[0].error == "" and alone.t[0] >= 1e-3
    finally:
        jc.BENDING_GEOMETRY = old


# ps-jet's drying law until 2026-12-25 (Yarin's law with a solid modulus; the entangled law since, docs/jet.md "Drying
# that converges"): the jet on which the two step checks below were shown to matter. With the entangled law the
# checks matter more (measured, dt_safety 0.5): without bending the top is thrown back at 0.25 ms with the stiffness
# check off; with bending at 0.34 ms with the stiffness check alone, while the bending check alone, or both, run.
YARIN_PS_JET = {"jet.rheology": "yarin", "jet.solid_modulus_Pa": 1e6}


def test_viscous_bending_bound_is_checked_every_step():
    """ps-jet (Yarin's law) with viscous bending: the fresh jet rams the start-up column's top, which crumples into a tangle
    of 7-50 µm segments whose ends whirl 20-36 m/s apart. Each frame starts within the geometric bound, but
    within a frame of 8 or more steps the tangle outruns it and the top is thrown back; the device's check every
    step (kernels/jet.py hold_for_bending) ends such a frame at once, and the jet runs. At dt_safety 0.5 (pinned: at
    0.25 the frames are too short for the tangle to outrun the bound, so the check could not be shown to matter).
    Measured with the mean kick (2026-12-25): with the bending check, with or without the stiffness check
    (hold_for_stiffness), the jet runs to 0.6 ms; without it the top is thrown back, at 0.32 ms with the stiffness
    check and at 0.53 ms with neither. (With the plain kick before, either check alone ran it: the tangle's
    segments are also the stiff ones, and which runs a chaotic start-up survives is not a property to pin.)"""
    sc = wf.load_scene("ps-jet").with_overrides({"jet.viscous_bending": True, "solver.dt_safety": 0.5, **YARIN_PS_JET})
    for stiffness in (False, True):
        b = JetBatch([JetConfig.from_scene(sc)], "cpu")
        b.bending_hold, b.stiffness_hold = True, stiffness
        b.run_until(6e-4)
        assert b.logs[0].error == "" and b.t[0] >= 6e-4, stiffness
    for stiffness in (False, True):
        late = JetBatch([JetConfig.from_scene(sc)], "cpu")
        late.bending_hold, late.stiffness_hold = False, stiffness
        with pytest.raises(wf.SimulationError, match="pushed back up past the nozzle"):
            late.run_until(6e-4)


def _host_w2_max(b, j=0):
    """s⁻²: config.stable_dt's stiffest mode ω² of jet j's current device state (its step before dt_safety, inverted)."""
    import warpfiber.jet.config as jc
    n, d, c = int(b.n[j]), b.d, b.cfgs[j]
    dt = jc.stable_dt(c, *(d[k].numpy()[j, :n] for k in ("x", "vol", "G", "theta", "q", "m")), b.nozzle[j])
    return (jc.STABILITY[c.integrator] * c.dt_safety / dt) ** 2


def test_gpu_copy_path_gives_the_shared_run():
    """A GPU's batch copies its state to the host between frames (JetBatch._fetch: pinned mirrors, one wait a
    readback); on the CPU the kernels work on the host's arrays. The copy path, run on the CPU, must give the
    shared run bit for bit over inserts and splits of two jets that end their frames at different steps."""
    cfgs = [JetConfig.from_scene(wf.load_scene("ps-jet").with_overrides({"jet.perturbation_phase_deg": p}))
            for p in (0.0, 90.0)]
    runs = []
    for shared in (None, False):
        b = JetBatch(cfgs, "cpu", shared=shared)
        assert b.shared is (shared is None)
        b.run_until(0.4e-3)
        runs.append(b)
    a, b = runs
    assert all(lg.inserted > 3 for lg in a.logs)  # the host acted between frames
    assert np.array_equal(a.n, b.n) and np.array_equal(a.t, b.t)
    for k in ("x", "v", "vol", "sig"):
        assert np.array_equal(a.h[k], b.h[k]), k
    assert [lg.steps for lg in a.logs] == [lg.steps for lg in b.logs]
    assert [lg.envelope for lg in a.logs] == [lg.envelope for lg in b.logs]


@needs_cuda
def test_gpu_batch_follows_the_cpu():
    """The card's path (device arrays, pinned readbacks waited for once a frame, captured graphs) against the CPU's:
    ps-jet's first 0.2 ms, two jets, the same steps and positions to round-off (a whipping jet's trajectories part
    later; docs/jet.md "The step within a frame" compares the flights)."""
    cfgs = [JetConfig.from_scene(wf.load_scene("ps-jet").with_overrides({"jet.perturbation_phase_deg": p}))
            for p in (0.0, 90.0)]
    runs = []
    for dev in ("cpu", "cuda:0"):
        b = JetBatch(cfgs, dev)
        b.run_until(0.2e-3)
        runs.append(b)
    a, g = runs
    assert not g.shared and np.array_equal(a.n, g.n)
    assert [lg.steps for lg in a.logs] == [lg.steps for lg in g.logs]
    for j in range(2):
        n = int(a.n[j])
        scale = float(np.abs(a.h["x"][j, :n]).max())
        assert np.abs(a.h["x"][j, :n] - g.h["x"][j, :n]).max() < 1e-9 * scale


def test_stiffness_bound_is_checked_every_step():
    """The step a frame picked at its start is checked against the state after every step (kernels/jet.py
    hold_for_stiffness): the device's ω² is config.stable_dt's, term for term (a limit a part in 1e9 under the
    host's stops the jet, a part in 1e9 over it does not), and a jet that got stiffer than its frame's step allows
    stops at once and goes on with a step the host picks from the new state. Without the check, frames of ps-jet
    (Yarin's law) at dt_safety 0.5 end with segments up to ~5× stiffer in ω than their step was picked for (ω dt ≈ 5.1 where the
    step allows 1: unstable) until the top is thrown back at 0.68 ms (with the plain kick before 2026-12-25 it ran, at
    up to 5.9×, and the frame-start pick let its flight come out 4.6 % long: docs/jet.md, "The step within a frame")."""
    import warp as wp

    from warpfiber.kernels.jet import hold_for_stiffness

    sc = wf.load_scene("ps-jet").with_overrides({"solver.dt_safety": 0.5, **YARIN_PS_JET})
    b = JetBatch([JetConfig.from_scene(sc)], "cpu")
    b.run_until(3e-4)
    w2 = _host_w2_max(b)
    d = b.d
    for scale, stops in ((1 - 1e-9, True), (1 + 1e-9, False)):
        n_b = wp.array(b.n.astype(np.int32), dtype=wp.int32, device="cpu")  # (the device's n is 0 between frames)
        lim = wp.array([w2 * scale], dtype=wp.float64, device="cpu")
        wp.launch(hold_for_stiffness, (1, b.C), inputs=[d["x"], d["vol"], d["G"], d["q"], d["m"], n_b, b.params, lim],
                  device="cpu")
        assert (int(n_b.numpy()[0]) == 0) == stops, scale
    # frames end where the state stiffens: without the check some frame ends far past its step's bound, with it
    # every frame's last step started within it (the step after is picked again), so the excess is one step's
    ends = {}
    for hold in (True, False):
        b = JetBatch([JetConfig.from_scene(sc)], "cpu")
        b.stiffness_hold = hold
        seen = []

        class Frames:
            def before_host(self, batch, jets):
                if 0 in jets:
                    seen.append(_host_w2_max(batch) / batch.w2_lim[0])

            def after_host(self, batch, jets):
                pass

        b.observers.append(Frames())
        if hold:
            b.run_until(1e-3)
        else:  # without the check the top is thrown back at 0.68 ms (mean kick, 2026-12-25); the frames before count
            with pytest.raises(wf.SimulationError, match="pushed back up past the nozzle"):
                b.run_until(1e-3)
        ends[hold] = np.array(seen)
    assert ends[False].max() > 10.0  # ω dt > 3× the bound at some frame's end (26.5 measured, 34.6 with the plain kick)
    assert (ends[True] > 1.0).sum() > 0.3 * len(ends[True])  # the check ended frames (499 of 717 measured)
    assert ends[True].max() < ends[False].max() / 3  # 6.0 measured: one step's stiffening, not a frame's


def _batch_state(b):
    return {k: b.h[k].copy() for k in b.h} | {"n": b.n.copy(), "t": b.t.copy(), "dt": b.dt.copy()}


def _batch_logs(b):
    return [(lg.landed_t, lg.landed_id, lg.inserted, lg.refined, lg.dry_unsplit, lg.steps, lg.pairs, lg.fed_volume,
             lg.error, len(lg.snaps), lg.done) for lg in b.logs]


@pytest.mark.parametrize("closure", ["free", "free-unrefined", "jetspin"])
def test_batch_host_terms_run_only_where_due(closure):
    """A large batch on a GPU was bound by the host's per-jet work between frames (256 jets: ~54 ms a
    frame): the host terms now run only for the jets a batch-wide test flags (landings, pruning,
    insertion, refinement, snapshots, errors, the end). With ``audit_due`` every jet's host terms run
    and a jet that was not flagged must come out unchanged (the engine raises otherwise); and the batch
    that skips must give the same beads, steps and logs bit for bit."""
    if closure.startswith("free"):
        seg = {"max_segment": math.inf, "collect_time": 0.0} if closure == "free-unrefined" else {"collect_time": 2e-5}
        cfgs = [base_cfg(**(PS | {"voltage": V} | seg)) for V in (10e3, 11e3, 12.5e3)]
    else:
        sc = wf.load_scene("jetspin-pvp")
        cfgs = [JetConfig.from_scene(sc.with_overrides({"jet.voltage_kV": V, "jet.collect_ms": 0.3}))
                for V in (8.5, 9.0, 9.5)]
    runs = []
    for audit in (True, False):
        b = JetBatch(cfgs, "cpu", fail_fast=False)
        b.audit_due = audit
        while b.frame():
            pass
        runs.append(b)
    ref, fast = runs
    lg = ref.logs
    assert all(x.error == "" for x in lg)
    assert sum(x.inserted for x in lg) > 20 and all(x.landed_t for x in lg)  # the paths under test ran
    if closure == "free":
        assert sum(x.refined for x in lg) > 0
    a, b = _batch_state(ref), _batch_state(fast)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert _batch_logs(ref) == _batch_logs(fast)


def test_stable_dt_batch_is_stable_dt_jet_by_jet():
    """The batch's step (all jets in one pass) equals the one-jet reference bit for bit, for jets of
    different lengths, for RK4's stress bound, for the viscous bending's geometric bound (the middle jet) and for
    JETSPIN's closure's travel bound (the last)."""
    from warpfiber.jet.config import segment_lengths, segment_lengths_batch, stable_dt, stable_dt_batch

    for integ in ("symplectic", "rk4"):
        cfgs = [base_cfg(**(PS | {"voltage": V, "integrator": integ, "insert_length": d, "viscous_bending": bend}
                            | ({"insertion_check": "step"} if top == "jetspin" else {})), top_closure=top)
                for V, d, bend, top in ((9e3, 100e-6, False, "free"), (11e3, 150e-6, True, "free"),
                                        (13e3, 250e-6, False, "jetspin"))]
        b = JetBatch(cfgs, "cpu")

        def running():  # (a finished jet's lumped masses are zeroed: it takes no more steps)
            return [j for j, lg in enumerate(b.logs) if not lg.done]

        for _ in range(30):  # until two running rows differ in length
            b.frame()
            if len({int(b.n[j]) for j in running()}) > 1:
                break
        live = running()
        assert len({int(b.n[j]) for j in live}) > 1  # rows of different lengths
        m, q = b.d["m"].numpy(), b.d["q"].numpy()
        assert all((m[j, :int(b.n[j])] > 0).all() for j in live)  # finite steps to compare
        h = b.h
        got = stable_dt_batch(cfgs, h["x"], h["vol"], h["G"], h["theta"], q, m, b.nozzle, b.n, h["v"])
        lengths = segment_lengths_batch(h["x"], b.nozzle, b.n)
        for j in live:
            c, n = cfgs[j], int(b.n[j])
            np.testing.assert_array_equal(lengths[j, :n], segment_lengths(h["x"][j, :n], b.nozzle[j]))
            want = stable_dt(c, h["x"][j, :n], h["vol"][j, :n], h["G"][j, :n], h["theta"][j, :n], q[j, :n], m[j, :n],
                             b.nozzle[j], h["v"][j, :n])
            assert got[j] == want and 0 < want < math.inf
            if c.viscous_bending or c.top_closure == "jetspin":  # the bounds on v are bounds: never longer without v
                free = stable_dt(c, h["x"][j, :n], h["vol"][j, :n], h["G"][j, :n], h["theta"][j, :n], q[j, :n],
                                 m[j, :n], b.nozzle[j])
                assert want <= free
                if c.top_closure == "jetspin":  # here the travel bound is what sets the step (measured ~10× shorter)
                    assert want < 0.5 * free


@pytest.mark.parametrize("scene,volts,t_end", [("jetspin-pvp", (8.5, 9.0, 10.0), 4e-3),
                                              ("ps-cone-jet", (10.0, 11.0, 12.0), 1.5e-3)])
def test_a_jet_in_a_batch_is_the_jet_alone(scene, volts, t_end):
    """Each jet keeps its own frames (its step, its frame length, its host terms), so a batch of different
    jets gives each the beads, clock and landings it gets alone, bit for bit. (A batch used to share one
    frame length, the shortest any jet needed: the jets' steps and insertions then depended on their
    neighbours in the batch, ±25 % in a 1 ms stream sample of the whipping cone jet.)"""
    sc = wf.load_scene(scene)
    over = {"jet.insert_length_um": 400.0} if scene == "ps-cone-jet" else {}
    cfgs = [JetConfig.from_scene(sc.with_overrides(over | {"jet.voltage_kV": V})) for V in volts]
    batch = JetBatch(cfgs, "cpu", fail_fast=False)
    batch.run_until(t_end)
    assert len({lg.steps for lg in batch.logs}) > 1  # the jets took different steps
    for j, c in enumerate(cfgs):
        alone = JetBatch([c], "cpu", fail_fast=False)
        alone.run_until(t_end)
        n = int(alone.n[0])
        assert int(batch.n[j]) == n and batch.t[j] == alone.t[0]
        for k in alone.h:
            np.testing.assert_array_equal(batch.h[k][j, :n], alone.h[k][0, :n], err_msg=f"jet {j}: {k}")
        assert _batch_logs(alone)[0] == _batch_logs(batch)[j]


def test_refinement_that_grows_the_arrays_conserves_the_fluid():
    """Splits that need more room than the arrays have: the arrays grow before the splits (a growth in
    the middle of them used to leave the rest writing to the old arrays: a split's halving lost, fluid
    made from nothing — found because a jet in a batch, whose arrays had grown earlier, differed from
    the same jet alone)."""
    from warpfiber.jet.config import segment_lengths

    b = JetBatch([base_cfg(**PS)], "cpu", capacity=8)  # small arrays, grown as the jet needs
    while b.logs[0].refined <= 5:
        b.frame()
        assert not b.logs[0].done
    c, n = b.cfgs[0], int(b.n[0])
    for f in (0.3, 0.2, 0.1, 0.05, 0.02):  # a refinement length that splits more segments than there is room for
        long = np.flatnonzero(segment_lengths(b.h["x"][0, :n], b.nozzle[0])[: n - 1] > f * c.max_segment)
        if n + len(long) > b.C:
            break
    assert n + len(long) > b.C
    b.cfgs[0] = c.with_(max_segment=f * c.max_segment)
    before = _totals(b)
    b.refine(0)
    b.upload()
    assert int(b.n[0]) == n + len(long)
    for x0, x1 in zip(before, _totals(b)):
        np.testing.assert_allclose(x1, x0, rtol=1e-12, atol=1e-30)


def _cone(**over):
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                      "jet.collect_ms": 1.0, "jet.stream_start": "landing", **over})
    b = JetBatch([JetConfig.from_scene(sc)], "cpu")
    while b.frame():
        pass
    return b


def test_the_probe_plane_observes_without_changing_the_jet():
    """The probe plane (jet.probe_height_mm) only records: the jet with it is the jet without it bit for bit;
    what crosses in the stream window is the dried stream, at the landing stream's speed within 2x."""
    plain, probed = _cone(), _cone(**{"jet.probe_height_mm": 5.0})
    for k in plain.h:
        np.testing.assert_array_equal(plain.h[k], probed.h[k], err_msg=k)
    assert _batch_logs(plain) == _batch_logs(probed)
    lg, n = probed.logs[0], int(probed.n[0])
    assert len(lg.probe_t) > len(lg.landed_t) > 50 and min(lg.probe_t) < min(lg.landed_t)
    assert len(set(lg.probe_id)) == len(lg.probe_id)  # each bead once
    s = jet_summary(probed.cfgs[0], lg, n)
    assert s["probe_stream_crossings"] > 20
    assert s["probe_polymer_fraction"] == pytest.approx(probed.cfgs[0].solid_fraction, rel=1e-6)
    assert 0.5 < s["probe_speed_m_s"] / s["deposition_velocity_median_m_s"] < 2.0


def test_the_probe_plane_counts_each_fluid_once():
    """Each segment's fluid is counted once, as its lower bead first crosses; a segment refined after it
    crossed passes the mark to its new bead (else its upper half would be counted again): crossed + the
    segments still above the plane = everything fed, exactly, on a jet that refines below the plane."""
    b = JetBatch([base_cfg(**(PS | {"probe_height": 0.05, "collect_time": 2e-5}))], "cpu")
    while b.frame():
        pass
    lg, h, n = b.logs[0], b.h, int(b.n[0])
    crossed = set(lg.probe_id)
    inherited = [i for i, t in zip(h["id"][0, :n], h["probe_t"][0, :n]) if t > 0 and i not in crossed]
    assert lg.refined > 0 and len(inherited) > 5 and len(lg.probe_t) > 20  # the path under test ran
    above = h["probe_t"][0, :n] == 0
    np.testing.assert_allclose(sum(lg.probe_vol0) + h["vol0"][0, :n][above].sum(), lg.fed_volume, rtol=1e-12)


def test_a_probe_plane_at_the_collector_records_what_the_landing_records():
    """A plane 1 nm above the collector is crossed in the step a bead lands: the probe's time, velocity,
    radius, polymer fraction and fluid are the landing's, bead by bead (the two kernels share bead_section)."""
    b = _cone(**{"jet.probe_height_mm": 1e-6})
    lg = b.logs[0]
    probe = dict(zip(lg.probe_id, zip(lg.probe_t, lg.probe_v, lg.probe_a, lg.probe_cp, lg.probe_vol0)))
    assert len(lg.landed_id) > 50
    for i, t, v, a, cp, vol0 in zip(lg.landed_id, lg.landed_t, lg.landed_v, lg.landed_a, lg.landed_cp,
                                    lg.landed_vol0):
        pt, pv, pa, pcp, pvol0 = probe[i]
        assert (pt, pa, pcp, pvol0) == (t, a, cp, vol0)
        np.testing.assert_array_equal(pv, v)


def test_weighted_median():
    from warpfiber.jet import weighted_median
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 10):
        x = rng.normal(size=n)
        assert weighted_median(x, np.ones(n)) == pytest.approx(float(np.median(x)), abs=1e-15)
    # a weight is a count: x with weight 3 is x three times
    x, w = np.array([1.0, 2.0, 5.0]), np.array([1.0, 3.0, 1.0])
    assert weighted_median(x, w) == float(np.median([1.0, 2.0, 2.0, 2.0, 5.0]))
    assert weighted_median(np.array([1.0, 9.0]), np.array([1.0, 4.0])) == 9.0


@pytest.mark.parametrize("over,key", [({"jet.probe_height_mm": 100.0}, "jet.probe_height_mm"),
                                      ({"jet.probe_height_mm": 5.0, "jet.collect_ms": 0.0}, "jet.probe_height_mm"),
                                      ({"jet.stream_start": "steady", "jet.collect_ms": 0.0, "jet.probe_height_mm": 0.0},
                                       "jet.stream_start")])
def test_a_probe_plane_the_jet_cannot_cross_is_refused(tmp_path, over, key):
    from warpfiber.errors import BadInputError
    with pytest.raises(BadInputError) as e:
        wf.load_scene("ps-cone-jet").with_overrides(over)
    assert e.value.key == key


def test_probe_summary_of_a_steady_stream_closed_form():
    """A steady dried stream crossing the plane, a bead every L/v with the fluid of its length L: every probe
    speed is v (the flux speed v N/(N−1): N segments over N−1 intervals), the diameters are the stream's,
    the fluid ratio what the nozzle gave, and beads of the start column or from before the first landing are
    left out."""
    from warpfiber.jet import JetLog, probe_summary
    cfg = JetConfig.from_scene(wf.load_scene("ps-cone-jet").with_overrides({"jet.probe_height_mm": 5.0,
                                                                            "jet.stream_start": "landing"}))
    N, v, a, cp, L = 400, 24.0, 0.8e-6, 0.9, 40e-6
    a_dry = float(cfg.dry_radius(a, cp))
    w = math.pi * a_dry**2 * L * cfg.polymer_density / (cfg.density * cfg.cp0)  # fluid of length L at the nozzle
    lg = JetLog()
    lg.n_initial, lg.first_land = 5, {"t": 1e-3}
    t = 1e-3 + np.arange(N) * L / v
    lg.probe_t = [0.5e-3] + list(t) + [2e-3]  # one before the first landing, one of the start column
    lg.probe_id = [10] + list(range(20, 20 + N)) + [3]
    lg.probe_v = [np.array([3.0, 4.0, -12.0])] * (N + 2)
    lg.probe_v[1:N + 1] = [np.array([0.0, 0.0, -v])] * N
    lg.probe_a, lg.probe_cp, lg.probe_vol0 = [a] * (N + 2), [cp] * (N + 2), [w] * (N + 2)
    lg.t = 5e-3
    lg.fed_volume = lg.initial_volume + w * v / L * lg.t  # the nozzle gives the stream's flux
    s = probe_summary(cfg, lg)
    assert s["probe_stream_crossings"] == N
    for k in ("probe_speed_m_s", "probe_speed_median_m_s", "probe_normal_speed_m_s"):
        assert s[k] == pytest.approx(v, rel=1e-12), k
    assert s["probe_flux_speed_m_s"] == pytest.approx(v * N / (N - 1), rel=1e-12)
    assert s["probe_diameter_dry_um"] == pytest.approx(2e6 * a_dry, rel=1e-12)
    assert s["probe_diameter_um"] == pytest.approx(2e6 * a, rel=1e-12)
    assert s["probe_mass_ratio"] == pytest.approx(N / (N - 1), rel=1e-12)


@pytest.mark.parametrize("bending", [False, True])
def test_two_beads_landed_on_one_spot(bending):
    """A straight jet coils in place: two landed beads on one spot (behind a loop still in the air, so no
    landed prefix is pruned) leave a segment of zero length. It neither moves nor deforms; the step
    (stable_dt), the stress and the snapshot's radii stay finite and the beads in the air fly on (before: a
    NaN step, then a NaN jet, or a ValueError)."""
    from warpfiber.jet.config import stable_dt

    cfg = base_cfg(distance=6e-3, initial_length=5e-3, voltage=5e3, charge_density=1.0, viscous_bending=bending,
                   dt_fixed=1e-6)
    b = JetBatch([cfg], "cpu")
    assert int(b.n[0]) == 5
    h = b.h
    h["x"][0, 0] = (1e-3, 0.0, 0.0)  # the leading bead landed, a loop (bead 1) in the air, beads 2 and 3 on one spot
    h["x"][0, 1] = (5e-4, 0.0, 2e-3)
    h["x"][0, 2:4] = 0.0
    h["frozen"][0, [0, 2, 3]] = 2  # landed and logged
    h["sig"][0, :5] = 1e3
    b.upload()
    free0 = h["x"][0, [1, 4]].copy()
    for _ in range(3):
        assert b.frame()
    n = int(b.n[0])
    assert n == 5 and np.isfinite(h["sig"][0, :n]).all() and np.isfinite(b.snapshot(0)[1]).all()
    assert 0 < stable_dt(cfg, h["x"][0, :n], h["vol"][0, :n], h["G"][0, :n], h["theta"][0, :n], b.d["q"].numpy()[0, :n],
                         b.d["m"].numpy()[0, :n], b.nozzle[0], h["v"][0, :n]) < math.inf
    assert np.isfinite(h["x"][0, :n]).all() and (h["x"][0, [1, 4]] != free0).any(axis=1).all()  # they fly on
    assert (h["x"][0, 2:4] == 0.0).all()
    # the zero-length segment is not strained: its stress only relaxes
    assert h["sig"][0, 2] == pytest.approx(1e3 * math.exp(-b.t[0] / cfg.relaxation_time), rel=1e-9)


def test_neck_count_recovers_segment_radii_from_snapshots(tmp_path):
    """tools/jet_necks.py (docs/jet.md, "Drying that converges"): a snapshot stores each bead's radius as the mean
    of its two segments' (JetBatch.snapshot), and the tool gets the segments' back exactly; on a synthetic
    straight jet with one segment drawn to a third of its neighbours' radius it counts that one neck, and none
    once the segment is as thick as the rest."""
    import h5py

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from jet_necks import necks, segment_radii

    sc = wf.load_scene("ps-jet").with_overrides({"jet.insert_length_um": 200.0, "jet.max_segment_um": 8000.0})
    b = JetBatch([JetConfig.from_scene(sc)], "cpu")
    b.run_until(0.2e-3)
    x, a, _, _ = b.snapshot(0)
    n = len(x)
    top = np.vstack([x[1:], b.nozzle[0][None, :]])
    a_seg = np.sqrt(b.h["vol"][0, :n] / (math.pi * np.linalg.norm(top - x, axis=1)))
    assert n > 5 and np.ptp(a_seg) > 0.1 * a_seg.max()  # a tapering jet: the recurrence has something to undo
    assert np.allclose(segment_radii(a), a_seg, rtol=1e-9, atol=0)

    def write(path, seg):
        z = 0.1 - np.linspace(0.0, 0.05, len(seg))[::-1]  # beads from 5 cm below the nozzle up to it
        bead = seg.copy()
        bead[1:] = 0.5 * (seg[1:] + seg[:-1])
        with h5py.File(path, "w") as f:
            g = f.create_group("jet/snapshots")
            g["time_s"] = np.array([0.012])
            g["offsets"] = np.array([0, len(seg)])
            g["position_m"] = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
            g["radius_m"] = bead
        return path

    seg = np.full(200, 1e-6)
    seg[120] = 0.3e-6
    assert necks(str(write(tmp_path / "neck.h5", seg)), 0.011, 0.014, 0.5)["necks"] == 1
    seg[120] = 1e-6
    assert necks(str(write(tmp_path / "none.h5", seg)), 0.011, 0.014, 0.5)["necks"] == 0


def test_a_changing_step_kicks_across_its_mean():
    """Symplectic Euler's velocities live at the half steps, so the kick that opens a frame whose step changed spans
    (dt_prev + dt)/2 (JetBatch._choose_steps, kernels/jet.py symplectic_update). Closed form: a bead falling
    freely (no charge, a vanishing modulus) under gravity through frames of 256 steps at 10 and 30 µs in turn lands
    where leapfrog at any steps puts it, z0 − g t²/2 − (g dt₀/2) t (the last term: the first kick is a full dt₀,
    not dt₀/2), to round-off; with each frame's first kick its own dt (``mean_kick`` False, the code before
    2026-12-25) the velocity jumps by g Δdt/2 at every change and the fall is off by ~5e-4 of itself."""
    cfg = base_cfg(charge_density=0.0, viscosity=1e-20, gravity=9.81, dt_fixed=1e-5, snapshot_interval=1.0,
                   integrator="symplectic")
    err = {}
    for mean in (True, False):
        b = JetBatch([cfg], "cpu")
        b.mean_kick = mean
        z0 = float(b.h["x"][0, 0, 2])
        for k in range(6):
            b.cfgs[0] = cfg.with_(dt_fixed=(1e-5, 3e-5)[k % 2])  # (cfgs are read every frame)
            assert b.frame()
        t, z = float(b.t[0]), float(b.h["x"][0, 0, 2])
        assert t == pytest.approx(3 * 256 * (1e-5 + 3e-5), rel=1e-12)
        closed = z0 - 9.81 * t**2 / 2 - 9.81 * 1e-5 / 2 * t
        err[mean] = abs(z - closed) / (z0 - closed)
    assert err[True] < 1e-11
    assert err[False] > 1e-4


def test_jet_ensemble_varies_a_key_and_pairs_on_it(tmp_path, capsys):
    """tools/jet_ensemble.py ``--vary`` (jetspin-pvp is axisymmetric: a phase only turns it, so its members differ in
    another key): each row carries the key and its value, the batch takes each value (the members' landings differ),
    ``--table`` pairs the steps on that value; ``--kick plain`` runs only as a batch (exit 2 otherwise)."""
    import json

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import jet_ensemble

    out = tmp_path / "pvp.jsonl"
    args = ["--scene", "jetspin-pvp", "--batch", "--vary", "jet.perturbation_amplitude_um=4,16", "--set",
            "jet.top_closure=free", "jet.collect_ms=0", "--kick", "plain", "-o", str(out)]
    assert jet_ensemble.main(args + ["--dt-safety", "0.5", "0.25"]) == 0
    rows = [json.loads(line) for line in open(out)]
    assert [(r["member"], r["dt_safety"]) for r in rows] == [(4.0, 0.5), (16.0, 0.5), (4.0, 0.25), (16.0, 0.25)]
    assert all(r["vary"] == "jet.perturbation_amplitude_um" and r["kick"] == "plain" and "error" not in r for r in rows)
    assert rows[0]["flight_time_ms"] != rows[1]["flight_time_ms"]  # (the amplitude reached the jets)
    capsys.readouterr()
    assert jet_ensemble.main(["--table", str(out)]) == 0
    assert "flight_time_ms at 0.5 against 0.25, paired by member" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        jet_ensemble.main(["--scene", "jetspin-pvp", "--kick", "plain"])
    assert e.value.code == 2
