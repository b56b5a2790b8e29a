"""Three-point bending (dissertation Figs. 3.7–3.8): dynamic relaxation vs a static Newton solve."""

import numpy as np
import pytest

from warpfiber.errors import BadInputError
from warpfiber.mat.bending import BendingTest, calibrate_ks

D, SPAN, RHO = 420e-9, 10e-6, 1145.0


def newton_equilibrium(x0, held, k, delta, mid):
    """Static equilibrium of the planar chain (1st + 2nd neighbour springs, stiffness k N/m) with
    the ``held`` beads fixed and the mid bead at depth ``delta``: Newton on the spring energy.
    Returns the tip force (N). Independent of the Warp code: numpy, analytic gradient and Hessian."""
    n = len(x0)
    p = x0[:, [0, 2]].copy()
    tri = -delta * (1 - np.abs(2 * x0[:, 0] / x0[-1, 0] - 1))
    p[:, 1] = np.where(np.isin(np.arange(n), held), 0.0, tri)
    p[mid, 1] = -delta
    bonds = [(i, i + 1) for i in range(n - 1)] + [(i, i + 2) for i in range(n - 2)]
    rest = {b: np.linalg.norm(x0[b[1]] - x0[b[0]]) for b in bonds}
    free = [i for i in range(n) if i not in held]
    idx = {b: j for j, b in enumerate(free)}
    for _ in range(100):
        g = np.zeros((n, 2))
        H = np.zeros((2 * len(free), 2 * len(free)))
        for (i, j) in bonds:
            d = p[i] - p[j]
            l = np.linalg.norm(d)
            u = d / l
            f = k * (l - rest[(i, j)]) * u
            g[i] += f
            g[j] -= f
            h = k * ((1 - rest[(i, j)] / l) * np.eye(2) + rest[(i, j)] / l * np.outer(u, u))
            for a, sa in ((i, 1), (j, -1)):
                for b, sb in ((i, 1), (j, -1)):
                    if a in idx and b in idx:
                        H[2 * idx[a]:2 * idx[a] + 2, 2 * idx[b]:2 * idx[b] + 2] += sa * sb * h
        r = np.concatenate([g[i] for i in free])
        if np.abs(r).max() < 1e-14 * k * SPAN:
            break
        step = np.linalg.solve(H, -r)
        for i in free:
            p[i] += step[2 * idx[i]:2 * idx[i] + 2]
    assert np.abs(r).max() < 1e-10 * k * SPAN, "Newton did not converge"
    return -g[mid, 1]  # the chain's force on the mid bead (+z, minus the energy gradient): the tip pushes down with this


@pytest.mark.parametrize("supports", ["clamped", "pinned"])
def test_relaxed_force_matches_static_newton(supports):
    t = BendingTest(D, SPAN, 5e18, 8e6, RHO, supports=supports)
    held = [0, t.n_seg, t.mid] + ([1, t.n_seg - 1] if supports == "clamped" else [])
    k = t.ks * t.mass
    for delta in (0.2e-6, 0.5e-6):
        r = t.deflect(delta)
        ref = newton_equilibrium(t.x0, held, k, delta, t.mid)
        assert r.force == pytest.approx(ref, rel=2e-3)


def test_cubic_small_deflection_and_linear_in_ks():
    """No linear bending stiffness: F ∝ δ³ for small δ; at rest F ∝ κ_s and κ_d plays no role."""
    a = BendingTest(D, SPAN, 5e18, 8e6, RHO)
    f1, f2 = a.deflect(0.05e-6).force, a.deflect(0.1e-6).force
    assert f2 / f1 == pytest.approx(8.0, rel=0.05)
    b = BendingTest(D, SPAN, 1e19, 3e7, RHO)
    assert b.deflect(0.1e-6).force == pytest.approx(2 * f2, rel=2e-3)


def test_calibrate_inverse_reproduces_target():
    ks, _ = calibrate_ks(0.2, 0.3e-6, diameter=D, span=SPAN, ks=5e18, kd=8e6, density=RHO)
    r = BendingTest(D, SPAN, ks, 8e6, RHO).deflect(0.3e-6)
    assert r.slope == pytest.approx(0.2, rel=2e-3)


def test_bad_arguments():
    with pytest.raises(BadInputError):
        BendingTest(D, SPAN, 5e18, 8e6, RHO, supports="glued")
    with pytest.raises(BadInputError):
        BendingTest(D, 3 * D, 5e18, 8e6, RHO)
