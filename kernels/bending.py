"""Kernels of the single-fibre three-point bending test (dissertation Figs. 3.7–3.8).

Displacement control: the support beads and the loaded mid bead are held at prescribed positions
(``pinned`` (N,) int32: 1 = held at ``x_pin``); the free beads relax under the Kelvin–Voigt chain
forces. The force the tip must apply is the reaction on the held mid bead.
"""

import warp as wp

from .chain import chain_accel

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.kernel
def hold_pinned(pinned: wp.array(dtype=wp.int32), x_pin: wp.array(dtype=wp.vec3d),
                x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d)):
    """Put held beads back at ``x_pin`` (m) with zero velocity after the integration step."""
    i = wp.tid()
    if pinned[i] == 1:
        x[i] = x_pin[i]
        v[i] = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))


@wp.kernel
def reaction_accel(i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                   first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
                   rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64),
                   ks: wp.float64, kd: wp.float64, out: wp.array(dtype=wp.vec3d)):
    """Acceleration (m/s²) the chain exerts on held bead ``i``; the holder applies minus this."""
    out[0] = chain_accel(i, x, v, first, last, rest1, rest2, ks, kd)


@wp.kernel
def max_free_speed(pinned: wp.array(dtype=wp.int32), v: wp.array(dtype=wp.vec3d),
                   out: wp.array(dtype=wp.float32)):
    """Largest speed (m/s) of the free beads, into ``out[0]`` (zero it first)."""
    i = wp.tid()
    if pinned[i] == 0:
        wp.atomic_max(out, 0, wp.float32(wp.length(v[i])))
