"""The fibre orientation tensor (warpfiber/analysis/orientation.py) against exact cases."""

import math

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.analysis.orientation import fiber_orientation, orientation_tensor


def test_isotropic_in_plane_lines():
    """Evenly spaced in-plane directions (any length): a_xx = a_yy = 1/2, a_zz = 0 exactly."""
    phi = np.arange(12) * math.pi / 12
    d = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1) * 3e-6
    a = orientation_tensor(d)
    np.testing.assert_allclose(a, np.diag([0.5, 0.5, 0.0]), atol=1e-15)


def test_isotropic_3d_set():
    """The 6 axes of an icosahedron (a spherical 2-design): 1/3 each, no off-diagonal part."""
    g = (1 + math.sqrt(5)) / 2
    d = np.array([[0, 1, g], [0, 1, -g], [1, g, 0], [1, -g, 0], [g, 0, 1], [-g, 0, 1]], float)
    np.testing.assert_allclose(orientation_tensor(d), np.eye(3) / 3, atol=1e-15)


def test_length_weighting_and_alignment():
    """A long x segment and a short y one weigh by length; parallel fibres have anisotropy 1."""
    a = orientation_tensor(np.array([[3.0, 0, 0], [0, 1.0, 0]]))
    assert a[0, 0] == pytest.approx(0.75) and a[1, 1] == pytest.approx(0.25)
    x = np.array([[0, 0, 1], [1, 1, 1], [2, 2, 1], [0, 5, 2], [1, 6, 2], [2, 7, 2]], float) * 1e-6
    o = fiber_orientation({"beads/position_m": x, "fibers/offsets": np.array([0, 3, 6])})
    assert o["in_plane_anisotropy"] == pytest.approx(1.0) and o["in_plane_direction_deg"] == pytest.approx(45.0)
    assert o["out_of_plane_angle_deg"] == pytest.approx(0.0, abs=1e-9)


def test_a_deposited_mat():
    """A real mat: symmetric, unit trace, almost in-plane (fibres fall flat), its anisotropy small
    (random in-plane angles) and the histogram a distribution."""
    res = wf.run(wf.load_scene("ps-mat").with_overrides({"domain.size_um": [40.0, 40.0],
                                                         "fibers.basis_weight_gsm": 1.0}), device="cpu")
    o = fiber_orientation(res)
    a = np.array(o["orientation_tensor"])
    np.testing.assert_allclose(a, a.T, atol=1e-15)
    assert np.trace(a) == pytest.approx(1.0, abs=1e-12)
    assert a[2, 2] < 0.05 and o["out_of_plane_angle_deg"] < 10.0
    assert 0.0 <= o["in_plane_anisotropy"] <= 1.0
    assert sum(o["out_of_plane_histogram"]["length_fraction"]) == pytest.approx(1.0)
