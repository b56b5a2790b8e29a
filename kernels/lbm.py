"""Lattice Boltzmann D3Q19, two-relaxation-time, for steady creeping flow through a voxel image.

Lattice units: node spacing 1, time step 1, reference density 1. The populations are stored as their
deviation from the rest state, f_i − w_i (float32 keeps its digits for the small flow signal), in one
flat array, direction-major: ``f[i * N + n]`` for node n = x + nx (y + ny z). The domain is periodic
on all three axes (the host adds fluid buffer layers along z where the sample does not tile).

Each step pulls the post-collision populations of the neighbours (halfway bounce-back: a population
that would come from a solid node is the one this node sent towards it, reversed), then collides:
the Stokes (linear) equilibrium e_i = w_i (ρ' + 3 c_i·u), with ρ' = ρ − 1, relaxed by TRT, ω⁺ on the
symmetric and ω⁻ on the antisymmetric part of each pair (i, ī), plus the body force g as Guo's
antisymmetric term (1 − ω⁻/2) 3 w_i c_i·g, and u = Σ c_i f_i + g/2. The scheme is linear in g: its
steady state is the Stokes flow, whatever the magnitude of g. With Λ = (1/ω⁺ − ½)(1/ω⁻ − ½) = 3/16
the bounce-back wall sits exactly halfway between nodes and the permeability does not depend on the
viscosity (Ginzburg 2008; tests/test_flow.py checks both).

The stream-collide kernel is written out direction by direction in ``lbm_d3q19.py``; this module
holds its helpers, the moments and the flux sum.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

Q = 19


@wp.func
def wrap(a: int, n: int):
    """a in [−1, n] wrapped into [0, n) (a branch, not an integer division)."""
    if a < 0:
        return a + n
    if a >= n:
        return a - n
    return a


@wp.func
def arriving(f: wp.array2d(dtype=float), solid: wp.array(dtype=wp.uint8), n: int, m: int, i: int, o: int):
    """Population i arriving at node n from its source node m = n − c_i: m's post-collision f_i, or,
    where m is solid, n's own f_o (o = ī) bounced back halfway."""
    if solid[m] != wp.uint8(0):
        return f[o, n]
    return f[i, m]


@wp.kernel
def flux_z(f: wp.array2d(dtype=float), solid: wp.array(dtype=wp.uint8), cz: wp.array(dtype=int),
           gz: float, total: wp.array(dtype=wp.float64)):
    """Σ over fluid nodes of u_z from the stored post-collision populations: their momentum is
    j + g (collision adds g), so u = j + g/2 = Σ c f* − g/2 (at steady state, where each step repeats
    the last). For the residual only: atomics make its last digits depend on the order."""
    n = wp.tid()
    if solid[n] != wp.uint8(0):
        return
    s = float(0.0)
    for i in range(Q):
        s += float(cz[i]) * f[i, n]
    wp.atomic_add(total, 0, wp.float64(s - 0.5 * gz))


@wp.kernel
def moments(f: wp.array2d(dtype=float), solid: wp.array(dtype=wp.uint8), cx: wp.array(dtype=int),
            cy: wp.array(dtype=int), cz: wp.array(dtype=int), g: wp.vec3, rho_out: wp.array(dtype=float),
            u_out: wp.array(dtype=wp.vec3)):
    """Density deviation ρ' and velocity u of every node from its stored post-collision populations:
    collision keeps the mass and adds g to the momentum, so ρ' = Σ f* and u = j + g/2 = Σ c f* − g/2
    (at steady state, where each step repeats the last). 0 on solid nodes."""
    n = wp.tid()
    if solid[n] != wp.uint8(0):
        rho_out[n] = 0.0
        u_out[n] = wp.vec3()
        return
    rho = float(0.0)
    j = wp.vec3()
    for i in range(Q):
        fi = f[i, n]
        rho += fi
        j += fi * wp.vec3(float(cx[i]), float(cy[i]), float(cz[i]))
    rho_out[n] = rho
    u_out[n] = j - 0.5 * g
