"""Kelvin–Voigt bead chains (the fibres in flight): bond forces and the explicit step.

Mobile beads: positions ``x`` / velocities ``v`` (N, vec3d, m and m/s), stored *unwrapped* so a
chain is continuous across the periodic boundary; ``first``/``last`` (N, int32) are the index range
of the bead's chain; ``chain``/``chain_on`` map a bead to its slot and whether the slot is active.
"""

import warp as wp

from .laws import kelvin_voigt_accel

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.func
def chain_accel(i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
                rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64),
                ks: wp.float64, kd: wp.float64):
    """Acceleration (m/s²) of bead i from its Kelvin–Voigt bonds to i±1 (rest length
    ``rest1[min]``) and i±2 (``rest2[min]``) within its chain."""
    f = first[i]
    l = last[i]
    xi = x[i]
    vi = v[i]
    a = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    if i - 1 >= f:
        a = a + kelvin_voigt_accel(xi, x[i - 1], vi, v[i - 1], rest1[i - 1], ks, kd)
    if i + 1 <= l:
        a = a + kelvin_voigt_accel(xi, x[i + 1], vi, v[i + 1], rest1[i], ks, kd)
    if i - 2 >= f:
        a = a + kelvin_voigt_accel(xi, x[i - 2], vi, v[i - 2], rest2[i - 2], ks, kd)
    if i + 2 <= l:
        a = a + kelvin_voigt_accel(xi, x[i + 2], vi, v[i + 2], rest2[i], ks, kd)
    return a


@wp.kernel
def integrate_chains(
    x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
    first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
    rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64),
    ks: wp.array(dtype=wp.float64), kd: wp.float64, accel_ext: wp.vec3d, dt_s: wp.array(dtype=wp.float64),
    chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32),
    x_out: wp.array(dtype=wp.vec3d), v_out: wp.array(dtype=wp.vec3d),
):
    """Symplectic (semi-implicit) Euler step of the Kelvin–Voigt chains (:func:`chain_accel`);
    ``ks[c]`` is chain c's κ_s (s⁻²: each fibre its own, polydisperse mats);
    ``accel_ext`` is the body force per mass (m/s²); ``dt_s[0]`` the step (s), a device scalar so that
    a captured graph serves every step size. Beads of chains with ``chain_on[chain[i]]``
    = 0 (idle slots) are copied unchanged. Reads x, v; writes x_out, v_out."""
    i = wp.tid()
    c = chain[i]
    if chain_on[c] == 0:
        x_out[i] = x[i]
        v_out[i] = v[i]
        return
    dt = dt_s[0]
    a = accel_ext + chain_accel(i, x, v, first, last, rest1, rest2, ks[c], kd)
    vn = v[i] + a * dt
    v_out[i] = vn
    x_out[i] = x[i] + vn * dt


@wp.kernel
def chain_max_speed(v: wp.array(dtype=wp.vec3d), chain: wp.array(dtype=wp.int32),
                    out: wp.array(dtype=wp.float32)):
    """out[c] = max over the beads of chain c of |v| (m/s); out (n_chains,) must be zeroed first."""
    i = wp.tid()
    wp.atomic_max(out, chain[i], wp.float32(wp.length(v[i])))


@wp.kernel
def chain_max_travel(x: wp.array(dtype=wp.vec3d), x0: wp.array(dtype=wp.vec3d), chain: wp.array(dtype=wp.int32),
                     inv_t_s: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float32)):
    """out[c] = max over the beads of chain c of |x − x0| · inv_t_s[0] (1/s, the frame's inverse
    duration, a device scalar): the mean speed over a frame (m/s) from its start positions x0 (m);
    out (n_chains,) must be zeroed first."""
    i = wp.tid()
    wp.atomic_max(out, chain[i], wp.float32(wp.length(x[i] - x0[i]) * inv_t_s[0]))
