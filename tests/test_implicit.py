"""The mats' linearly implicit Euler integrator (kernels/chain_implicit.py: implicit_chains)."""

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.errors import BadInputError
from warpfiber.mat import MatEngine
from warpfiber.mat.config import MatConfig, stable_dt
from warpfiber.mat.solver import ChainModel, ChainSolver

from test_mat import BASE, capsule_gaps, line


def _solver(chains, ks, kd, dt, accel=(0.0, 0.0, 0.0), theta=1.0, implicit_solver=None):
    """An implicit ChainSolver over ``chains`` (their rest shape) with an empty deposit, far above it."""
    from warpfiber.mat.deposit import Deposit

    model = ChainModel.from_polylines(chains, [1.5e-6] * len(chains), "cpu")
    dep = Deposit(1e-3, 1e-3, 16, 20e-6, 1.5e-6, "cpu")
    sol = ChainSolver(model, dep, ks, kd, accel, dt, integrator="implicit", theta=theta,
                      implicit_solver=implicit_solver)
    sol.set_escape_height(1.0)
    return model, sol


def _dense_step(x, v, rest1, rest2, bounds, ks, kd, h, g, theta=1.0):
    """Numpy twin of the θ-step: assemble M = I + θh κ_d L + θ²h² K densely per chain, solve
    M Δ = h a(x, v) − θh² K v, and return v' = v + Δ (and x' = x + h (v + θΔ))."""
    out = np.zeros_like(v)
    xo = np.zeros_like(x)
    for s0, s1 in bounds:
        m = s1 - s0
        A = np.eye(3 * m)
        Kfull = np.zeros((3 * m, 3 * m))
        Lfull = np.zeros((3 * m, 3 * m))
        f = np.zeros(3 * m)
        for i in range(m):
            for off, rest in ((1, rest1), (2, rest2)):
                j = i + off
                if j >= m:
                    continue
                d = x[s0 + i] - x[s0 + j]
                L = np.linalg.norm(d)
                n = d / L
                K = ks * (np.outer(n, n) + max(0.0, 1 - rest[s0 + i] / L) * (np.eye(3) - np.outer(n, n)))
                I, J = slice(3 * i, 3 * i + 3), slice(3 * j, 3 * j + 3)
                for M, blk in ((Kfull, K), (Lfull, np.eye(3))):
                    M[I, I] += blk
                    M[J, J] += blk
                    M[I, J] -= blk
                    M[J, I] -= blk
                fs = -ks * (L - rest[s0 + i]) * n
                f[I] += fs
                f[J] -= fs
        A = np.eye(3 * m) + theta * h * kd * Lfull + theta**2 * h * h * Kfull
        vv = v[s0:s1].reshape(-1)
        acc = f + np.tile(g, m) - kd * Lfull @ vv
        delta = np.linalg.solve(A, h * acc - theta * h * h * Kfull @ vv)
        out[s0:s1] = (vv + delta).reshape(m, 3)
        xo[s0:s1] = x[s0:s1] + h * (vv + theta * delta).reshape(m, 3)
    return out, xo


@pytest.mark.parametrize("solver", ["sweep", "pcr"])
@pytest.mark.parametrize("theta", [1.0, 0.6])
def test_banded_solve_matches_dense_numpy_solve(wp, theta, solver):
    """Chains of odd and even lengths (7, 12, 33: one to five reduction levels), bent, stretched
    and compressed, random velocities, and an idle fourth chain: one implicit step, by the serial
    sweep or by parallel cyclic reduction, equals the dense solve of the same linear system (the
    factorization, the chain boundaries and the dummy bead of odd chains are right); the idle
    chain is left as it was."""
    rng = np.random.default_rng(3)
    chains = []
    for m in (7, 12, 33, 5):
        t = np.arange(m) * 3e-6
        chains.append(np.stack([t, 4e-6 * np.sin(t / 8e-6), 1e-4 + 0 * t], axis=1))
    ks, kd, h, g = 1e17, 1e8, 3e-9, (0.0, 0.0, -1.1e5)
    model, sol = _solver(chains, ks, kd, h, g, theta, implicit_solver=solver)
    sol.set_active([True, True, True, False])
    n = model.n
    x = np.concatenate(chains) + rng.normal(scale=0.3e-6, size=(n, 3))  # off the rest shape
    v = rng.normal(scale=2.0, size=(n, 3))
    sol.state.assign(x, v)
    sol.chain_term()
    got = sol.stage.v.numpy()
    want, want_x = _dense_step(x, v, model.rest1.numpy(), model.rest2.numpy(), [(0, 7), (7, 19), (19, 52)],
                               ks, kd, h, g, theta)
    want[52:], want_x[52:] = v[52:], x[52:]  # idle
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    np.testing.assert_allclose(sol.stage.x.numpy(), want_x, rtol=1e-12, atol=1e-18)
    if theta == 1.0:  # backward Euler: x' = x + h v'
        np.testing.assert_allclose(want_x[:52], x[:52] + h * want[:52], rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("omega_h, theta", [(0.1, 1.0), (100.0, 1.0), (0.1, 0.6), (100.0, 0.6)])
def test_axial_dumbbell_follows_the_theta_map(wp, omega_h, theta):
    """Two beads oscillating along their bond: the spring is linear in the bond length there, so
    the linearized step is exactly the θ-method on u'' = −ω² u − c u' (ω² = 2 κ_s, c = 2 κ_d):
    (1 + θhc + θ²h²ω²) Δ = h(−ω² u − c w) − θh²ω² w, w' = w + Δ, u' = u + h (w + θΔ) (θ = 1:
    backward Euler). At ω h = 100 (200× the explicit limit) the amplitude decays instead of
    blowing up."""
    ks, kd = 1e16, 1e6
    w2, c = 2 * ks, 2 * kd
    h = omega_h / np.sqrt(w2)
    rest = 3e-6
    chains = [np.array([[0.0, 0.0, 1e-4], [rest, 0.0, 1e-4]])]
    model, sol = _solver(chains, ks, kd, h, theta=theta)
    u0, w0 = 0.05 * rest, 3.0
    x = chains[0].copy()
    x[1, 0] += u0
    v = np.array([[-0.5 * w0, 0, 0], [0.5 * w0, 0, 0]])
    sol.state.assign(x, v)
    n = 50
    sol.advance(n)
    xs, vs = sol.state.x.numpy(), sol.state.v.numpy()
    u, w = u0, w0
    for _ in range(n):
        d = (h * (-w2 * u - c * w) - theta * h * h * w2 * w) / (1 + theta * h * c + theta**2 * h * h * w2)
        u, w = u + h * (w + theta * d), w + d
    # the frame's travel speed: largest bead displacement over the frame / its duration
    trav = np.linalg.norm(xs - x, axis=1).max() / (n * h)
    assert sol.travel_speed[0] == pytest.approx(trav, rel=1e-6)
    assert xs[1, 0] - xs[0, 0] - rest == pytest.approx(u, rel=1e-8, abs=1e-12 * rest)
    assert vs[1, 0] - vs[0, 0] == pytest.approx(w, rel=1e-8, abs=1e-9)
    np.testing.assert_allclose(xs[:, 1:], x[:, 1:], atol=1e-15)  # stays on its axis
    if omega_h > 2:
        assert abs(u) < 1e-3 * u0  # decayed (an explicit step this long would explode)


def test_undamped_chain_energy_never_grows_at_a_long_step(wp):
    """κ_d = 0 and a step 20× the explicit limit: backward Euler only dissipates — the chain's
    energy (kinetic + elastic) decreases from frame to frame and stays finite."""
    ks = 1e15
    h = 20 * stable_dt(ks, 0.0, 1.0)
    chains = [line_chain(24)]
    model, sol = _solver(chains, ks, 0.0, h)
    rng = np.random.default_rng(0)
    v = rng.normal(scale=0.5, size=chains[0].shape)
    sol.state.assign(chains[0], v - v.mean(axis=0))
    r1, r2 = model.rest1.numpy(), model.rest2.numpy()

    def energy():
        x, v = sol.state.x.numpy(), sol.state.v.numpy()
        l1 = np.linalg.norm(x[1:] - x[:-1], axis=1)
        l2 = np.linalg.norm(x[2:] - x[:-2], axis=1)
        return 0.5 * np.sum(v * v) + 0.5 * ks * (np.sum((l1 - r1[:-1]) ** 2) + np.sum((l2 - r2[:-2]) ** 2))

    e = [energy()]
    for _ in range(20):
        sol.advance(10)
        e.append(energy())
    e = np.array(e)
    assert np.all(np.isfinite(e))
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 0.5 * e[0]


def line_chain(m, spacing=3e-6):
    return np.stack([np.arange(m) * spacing, np.zeros(m), np.full(m, 1e-4)], axis=1)


def test_implicit_step_is_set_by_the_contacts_not_the_stiffness():
    stiff = wf.Scene.from_toml(BASE).with_overrides({"fibers.spring_N_m_kg": 2e19, "solver.integrator": "implicit"})
    cfg = MatConfig.from_scene(stiff)
    assert cfg.dt == pytest.approx(0.02 * cfg.diameter / cfg.velocity)
    explicit = MatConfig.from_scene(stiff.with_overrides({"solver.integrator": "symplectic"}))
    assert explicit.dt < cfg.dt / 30  # the explicit step at 2e19 is bounded by the bonds


def _crossing(integ, safety, rest=1e-3, theta=1.0, grow=1):
    """A fibre dropped across another (κ_s 1e12); returns (mean height of its ends, m; engine).
    A fixed step unless ``grow`` > 1 (solver.dt_growth)."""
    sc = wf.Scene.from_toml(BASE).with_overrides({"fibers.spring_N_m_kg": 1e12, "solver.integrator": integ,
                                                  "solver.dt_safety": safety, "solver.rest_speed_frac": rest,
                                                  "solver.implicit_theta": theta, "solver.dt_growth": grow})
    eng = MatEngine(MatConfig.from_scene(sc), "cpu")
    L = eng.cfg.fiber_length
    eng.deposit_fiber(line(eng.cfg, (30e-6 - L / 2, 30e-6, 0), (1, 0, 0)))
    eng.deposit_fiber(line(eng.cfg, (30e-6, 30e-6 - L / 2, 0), (0, 1, 0)))
    h = eng.deposit.numpy()
    a, b = h["x"][h["body"] == 0], h["x"][h["body"] == 1]
    assert capsule_gaps(a, b) >= eng.cfg.diameter * (1 - 0.01)
    assert eng.deposit.max_overlap() <= 0.01
    return b[[0, -1], 2].mean(), eng


def test_implicit_drape_converges_to_the_explicit_one():
    """The crossing fibre is frozen mid-sag (rest test 1e-3 v), so its shape depends on the
    transient: the implicit run converges to the explicit reference at first order in the step;
    left to settle (rest test 1e-4 v) both reach the same equilibrium (the ends on the substrate)."""
    ref, _ = _crossing("symplectic", 0.1)
    err = {s: abs(_crossing("implicit", s)[0] - ref) for s in (0.5, 0.1)}
    assert err[0.1] < err[0.5] / 3
    assert err[0.1] < 0.05 * 3e-6
    assert abs(_crossing("implicit", 0.5, theta=0.6)[0] - ref) < 0.8 * err[0.5]  # less numerical damping
    for integ in ("symplectic", "implicit"):
        ends, eng = _crossing(integ, 0.5, rest=1e-4)
        assert ends == pytest.approx(eng.cfg.radius, rel=1e-3)


def test_growing_step_keeps_the_drape_of_the_fixed_step_in_fewer_steps():
    """solver.dt_growth = 4: once the crossing fibre has slowed the step grows to 4 dt; its ends
    freeze where the fixed step froze them (within a quarter of that step's own error against the
    converged explicit reference) in well under its step count."""
    ref, _ = _crossing("symplectic", 0.1)
    fixed, e1 = _crossing("implicit", 0.5, theta=0.6)
    grown, e4 = _crossing("implicit", 0.5, theta=0.6, grow=4)
    assert e1.dt_max == e1.cfg.dt and e4.dt_max == 4 * e4.cfg.dt
    assert abs(grown - ref) < 1.25 * abs(fixed - ref)
    assert e4.solver.steps < 0.6 * e1.solver.steps


def test_step_level_rule():
    """choose_level: up one level a frame while the fastest bead (plus the field's pull over a
    frame) stays under v / 2**level; straight back to the base step when something is fast."""
    sc = wf.Scene.from_toml(BASE).with_overrides({"solver.integrator": "implicit", "solver.dt_growth": 8})
    eng = MatEngine(MatConfig.from_scene(sc), "cpu")
    v = eng.cfg.velocity
    assert eng.cfg.dt_levels == 3
    levels = []
    for _ in range(5):
        eng.choose_level(1e-3 * v)
        levels.append(eng.level)
    assert levels == [1, 2, 3, 3, 3]
    eng.choose_level(0.3 * v)  # 0.3 v at 2 dt would move 0.6 of the contact bound: level 1 at most
    assert eng.level == 1
    eng.choose_level(v)
    assert eng.level == 0
    fixed = MatConfig.from_scene(sc.with_overrides({"solver.dt_growth": 1}))
    assert fixed.dt_levels == 0
    stiff = MatConfig.from_scene(sc.with_overrides({"solver.integrator": "symplectic",
                                                    "fibers.spring_N_m_kg": 2e19}))
    assert stiff.dt_levels == 0  # the explicit step is at its stability bound already
    user = MatConfig.from_scene(sc.with_overrides({"solver.dt_s": 1e-9}))
    assert user.dt_levels == 0  # a step the user set is kept


@pytest.mark.parametrize("kind, integ", [("mat", "rk4"), ("jet", "implicit")])
def test_integrator_not_for_this_kind_is_refused(kind, integ):
    text = BASE if kind == "mat" else '[scene]\nkind = "jet"\n'
    with pytest.raises(BadInputError, match="solver.integrator") as e:
        wf.Scene.from_toml(text).with_overrides({"solver.integrator": integ})
    assert "auto" in str(e.value)


def test_process_scene_gives_its_jet_its_own_step_safety():
    """[process] jet_dt_safety is the jet's solver.dt_safety; the mat keeps solver.dt_safety; 0 = both alike."""
    from warpfiber.process import jet_scene_of, mat_scene_of

    sc = wf.load_scene("ps-process").with_overrides({"process.jet_dt_safety": 0.25})
    assert jet_scene_of(sc)["solver"]["dt_safety"] == 0.25
    assert mat_scene_of(sc, 2.0, 20.0)["solver"]["dt_safety"] == sc["solver"]["dt_safety"] == 0.5
    same = sc.with_overrides({"process.jet_dt_safety": 0.0})
    assert jet_scene_of(same)["solver"]["dt_safety"] == 0.5
    assert jet_scene_of(wf.load_scene("ps-process"))["solver"]["dt_safety"] == 0.5  # bundled: both alike (0)


def test_process_scene_passes_its_mat_integrator():
    from warpfiber.process import mat_scene_of

    sc = wf.load_scene("ps-process").with_overrides({"process.mat_integrator": "implicit"})
    assert sc["solver"]["integrator"] == "symplectic"  # the jet's
    mat = mat_scene_of(sc, 3.0, 20.0)
    assert mat["solver"]["integrator"] == "implicit"
    soft = wf.load_scene("ps-process").with_overrides({"process.mat_integrator": "auto", "fibers.spring_N_m_kg": 4.1e14})
    auto = mat_scene_of(soft, 3.0, 20.0)
    assert auto["solver"]["integrator"] == "auto"  # chosen from the stiffness: κ_s 4.1e14 is soft
    assert MatConfig.from_scene(auto).integrator == "symplectic"
    assert (mat["fibers"]["diameter_um"], mat["fibers"]["velocity_m_s"]) == (3.0, 20.0)
