"""Interaction laws against closed forms and brute force; the stable time step."""

import math

import numpy as np
import pytest
import warp as wp

from warpfiber.device import init_warp
from warpfiber.kernels.contact import segment_in_reach
from warpfiber.kernels.laws import bead_reach, closest_segment_segment, kelvin_voigt_accel
from warpfiber.kernels.periodic import min_image
from warpfiber.mat.config import CHAIN_EIGEN_MAX, stable_dt

init_warp()


@wp.kernel
def _kv(xi: wp.array(dtype=wp.vec3d), xj: wp.array(dtype=wp.vec3d), vi: wp.array(dtype=wp.vec3d),
        vj: wp.array(dtype=wp.vec3d), rest: wp.float64, ks: wp.float64, kd: wp.float64,
        out: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    out[i] = kelvin_voigt_accel(xi[i], xj[i], vi[i], vj[i], rest, ks, kd)


@wp.kernel
def _css(p1: wp.array(dtype=wp.vec3d), q1: wp.array(dtype=wp.vec3d), p2: wp.array(dtype=wp.vec3d),
         q2: wp.array(dtype=wp.vec3d), out: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    out[i] = closest_segment_segment(p1[i], q1[i], p2[i], q2[i])


@wp.kernel
def _mi(d: wp.array(dtype=wp.vec3d), lx: wp.float64, ly: wp.float64, out: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    out[i] = min_image(d[i], lx, ly)


def arr(a):
    return wp.array(np.asarray(a, np.float64), dtype=wp.vec3d, device="cpu")


def test_kelvin_voigt_closed_form():
    # bead j at distance l = 1.2 µm along (1,2,2)/3 from i, rest 1 µm: spring pulls i toward j
    u = np.array([1.0, 2.0, 2.0]) / 3.0
    xi, xj = np.zeros(3), 1.2e-6 * u
    vi, vj = np.array([0.0, 0.0, -3.0]), np.array([1.0, 0.0, 0.0])
    ks, kd, rest = 4e12, 2e6, 1e-6
    out = wp.zeros(1, dtype=wp.vec3d, device="cpu")
    wp.launch(_kv, 1, inputs=[arr([xi]), arr([xj]), arr([vi]), arr([vj]), rest, ks, kd], outputs=[out], device="cpu")
    # a = -ks (l - l0) (xi - xj)/l - kd (vi - vj) = ks * 0.2e-6 * u - kd * (vi - vj)
    expect = ks * 0.2e-6 * u - kd * (vi - vj)
    np.testing.assert_allclose(out.numpy()[0], expect, rtol=1e-12)


def _closest_brute(p1, q1, p2, q2, n=801):
    s = np.linspace(0, 1, n)
    a = p1 + s[:, None] * (q1 - p1)
    b = p2 + s[:, None] * (q2 - p2)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return d.min()


def test_closest_segment_segment_against_sampling():
    rng = np.random.default_rng(0)
    cases = [rng.normal(size=(4, 3)) for _ in range(60)]
    cases.append(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]))  # parallel
    cases.append(np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0], [1, 1, 0.0]]))  # point vs segment
    cases.append(np.array([[0, 0, 0], [0, 0, 0], [0, 2, 0], [0, 2, 0.0]]))  # point vs point
    c = np.array(cases)
    out = wp.zeros(len(c), dtype=wp.vec3d, device="cpu")
    wp.launch(_css, len(c), inputs=[arr(c[:, 0]), arr(c[:, 1]), arr(c[:, 2]), arr(c[:, 3])], outputs=[out],
              device="cpu")
    res = out.numpy()
    for (p1, q1, p2, q2), (s, t, dist) in zip(c, res):
        # the reported points are at the reported distance and no sampled pair is closer
        assert 0 <= s <= 1 and 0 <= t <= 1
        np.testing.assert_allclose(np.linalg.norm(p1 + s * (q1 - p1) - p2 - t * (q2 - p2)), dist, atol=1e-12)
        assert dist <= _closest_brute(p1, q1, p2, q2) + 1e-12
        assert dist >= _closest_brute(p1, q1, p2, q2) - 5e-3  # sample spacing ~ 4e-3
    assert res[-1][2] == pytest.approx(2.0)
    assert res[-3][2] == pytest.approx(1.0)


def test_min_image():
    out = wp.zeros(3, dtype=wp.vec3d, device="cpu")
    wp.launch(_mi, 3, inputs=[arr([[0.9, -0.9, 5], [0.4, 0.6, 0], [-2.2, 0.1, 1]]), 1.0, 2.0], outputs=[out],
              device="cpu")
    np.testing.assert_allclose(out.numpy(), [[-0.1, -0.9, 5], [0.4, 0.6, 0], [-0.2, 0.1, 1]], atol=1e-12)


def test_chain_laplacian_eigenvalue_bound():
    """The largest eigenvalue of a 1st+2nd-neighbour chain Laplacian approaches 6.25 from below."""
    n = 400
    L = np.zeros((n, n))
    for off in (1, 2):
        for i in range(n - off):
            L[i, i] += 1
            L[i + off, i + off] += 1
            L[i, i + off] -= 1
            L[i + off, i] -= 1
    lam = np.linalg.eigvalsh(L).max()
    assert lam <= CHAIN_EIGEN_MAX + 1e-9
    assert lam > CHAIN_EIGEN_MAX - 0.01


@pytest.mark.parametrize("ks, kd", [(1e14, 1e8), (5e18, 8e6), (1e10, 1e9), (3e20, 3e12)])
def test_stable_dt_is_on_the_jury_boundary(ks, kd):
    """At the returned step (safety 1) the stiffest mode sits on the stability boundary
    k h² + 2 c h = 4; the symplectic Euler map's spectral radius is < 1 just below it."""
    h = stable_dt(ks, kd, safety=1.0)
    k, c = CHAIN_EIGEN_MAX * ks, CHAIN_EIGEN_MAX * kd
    assert k * h * h + 2 * c * h == pytest.approx(4.0, rel=1e-9) or c * h == pytest.approx(2.0)
    for hh, stable in ((0.98 * h, True), (1.02 * h, False)):
        M = np.array([[1 - k * hh * hh, hh * (1 - c * hh)], [-k * hh, 1 - c * hh]])
        rho = max(abs(np.linalg.eigvals(M)))
        assert (rho < 1.0) == stable, (hh / h, rho)
    assert stable_dt(ks, kd) == pytest.approx(0.5 * h)


def test_every_kernel_module_is_forward_only(wp):
    """Adjoint code is never used and made the CUDA compile of the deposit module 13x slower
    (134 s vs 10 s for sm_90): every kernel module must switch it off."""
    import importlib
    import pkgutil

    import warpfiber.kernels as pkg

    names = [m.name for m in pkgutil.iter_modules(pkg.__path__)]
    assert {"deposit", "jet", "dust"} <= set(names)
    for name in names:
        mod = importlib.import_module(f"warpfiber.kernels.{name}")
        assert wp.get_module(mod.__name__).options["enable_backward"] is False, name


@wp.kernel
def _reach(x: wp.array(dtype=wp.vec3d), radius: wp.array(dtype=wp.float64), lx: wp.float64, ly: wp.float64,
           out: wp.array(dtype=wp.int32)):
    # case c: bead 5c + 1 (capsules to 5c and 5c + 2) against the segment 5c + 3 – 5c + 4
    c = wp.tid()
    i = 5 * c + 1
    reach = bead_reach(i, i - 1, i + 1, x) + radius[i]
    out[c] = int(segment_in_reach(x[i], reach, i + 2, x, radius, lx, ly))


def test_segment_in_reach_never_skips_a_contact():
    """The contact kernel's cheap test (kernels/contact.py ``segment_in_reach``) may skip a listed segment only if
    no capsule of the bead touches it: random pairs in a periodic box, and the tight case (the capsule pointing
    along the segment, the gap a hair under the contact distance, across the periodic boundary too)."""
    rng = np.random.default_rng(3)
    lx, ly = 20e-6, 30e-6
    cases, radii = [], []
    for _ in range(400):
        xi = rng.uniform(0, 1, 3) * [lx, ly, 5e-6]
        pts = [xi + rng.normal(scale=0.6e-6, size=3), xi, xi + rng.normal(scale=0.6e-6, size=3)]
        p0 = xi + rng.normal(scale=1.5e-6, size=3)
        p0[:2] += rng.integers(-1, 2, 2) * [lx, ly]  # the segment stored in another periodic image
        cases.append(pts + [p0, p0 + rng.normal(scale=0.6e-6, size=3)])
        radii.append(rng.uniform(0.2e-6, 0.6e-6, 5))
    for shift in (0.0, lx):  # the tight case, straight and across the boundary
        R, h, ri, rj = 0.8e-6, 0.5e-6, 0.4e-6, 0.3e-6
        for gap in ((ri + rj) * (1 - 1e-12), (ri + rj) * (1 + 1e-3)):
            xi = np.array([lx - 1e-6, 5e-6, 2e-6])
            e = np.array([1.0, 0.0, 0.0])
            p0 = xi + (R + gap) * e - [shift, 0, 0]
            cases.append([xi - 0.5 * R * e, xi, xi + R * e, p0, p0 + 2 * h * e])
            radii.append([ri, ri, ri, rj, rj])
    x = np.array(cases).reshape(-1, 3)
    r = np.array(radii).reshape(-1)
    out = wp.zeros(len(cases), dtype=wp.int32, device="cpu")
    wp.launch(_reach, len(cases), inputs=[arr(x), wp.array(r, dtype=wp.float64, device="cpu"), lx, ly],
              outputs=[out], device="cpu")
    ok = out.numpy()
    touching = []
    for c, pts in enumerate(cases):
        d = pts[3] - pts[1]
        d[:2] -= np.round(d[:2] / [lx, ly]) * [lx, ly]
        q0, q1 = pts[1] + d, pts[1] + d + (pts[4] - pts[3])
        rc = radii[c][1] + radii[c][3]
        touching.append(min(_closest_brute(pts[0], pts[1], q0, q1, 401),
                            _closest_brute(pts[1], pts[2], q0, q1, 401)) < rc)
    touching = np.array(touching)
    assert touching[-4] and touching[-2] and not touching[-3] and not touching[-1]
    assert ok[touching].all()  # never skips a contact
    assert ok[-4] and ok[-2]
    assert 20 < touching.sum() and (ok[~touching] == 0).mean() > 0.3  # and skips most of the others
