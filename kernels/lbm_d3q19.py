"""D3Q19 TRT stream-collide written out direction by direction (the scheme: kernels/lbm.py).

Directions i = 0 … 18 as in ``warpfiber.flow.lbm.C``, each odd one followed by its opposite; f[i, n]
the population deviation from rest at node n = x + nx (y + ny z); halfway bounce-back on solid nodes.
Nineteen scalars in registers: a loop over a 19-vector costs 3–4× on the CPU, where Warp's code copies
the vector at every element store. Source node of direction i: x − c_i (``xm`` = x − 1 wrapped, ...).
"""

import warp as wp

from .lbm import arriving, wrap

wp.set_module_options({"enable_backward": False})

W0 = wp.constant(1.0 / 3.0)
W1 = wp.constant(1.0 / 18.0)
W2 = wp.constant(1.0 / 36.0)


@wp.func
def collide_pair(f_out: wp.array2d(dtype=float), n: int, i: int, o: int, fa: float, fb: float, w: float,
                 cu: float, cg: float, rho: float, omega_p: float, omega_m: float, kf: float):
    """TRT on the pair (i, o = ī) with c_i·u = ``cu``, c_i·g = ``cg``, written to ``f_out``: ω⁺ relaxes
    the symmetric part to w ρ', ω⁻ the antisymmetric part to 3 w c·u; Guo's force kf w c·g
    (kf = 3 (1 − ω⁻/2))."""
    s = 0.5 * (fa + fb) - w * rho
    t = 0.5 * (fa - fb) - 3.0 * w * cu
    q = kf * w * cg
    f_out[i, n] = fa - omega_p * s - omega_m * t + q
    f_out[o, n] = fb - omega_p * s + omega_m * t - q


@wp.kernel
def stream_collide(f: wp.array2d(dtype=float), f_out: wp.array2d(dtype=float), solid: wp.array(dtype=wp.uint8),
                   nx: int, ny: int, nz: int, omega_p: float, omega_m: float, g: wp.vec3):
    """One step on every fluid node: pull from ``f``, collide (TRT, Stokes equilibrium, Guo force),
    write ``f_out``; solid nodes are skipped."""
    n = wp.tid()
    if solid[n] != wp.uint8(0):
        return
    x = n % nx
    y = (n // nx) % ny
    z = n // (nx * ny)
    xm = wrap(x - 1, nx)
    xp = wrap(x + 1, nx)
    ym = wrap(y - 1, ny)
    yp = wrap(y + 1, ny)
    zm = wrap(z - 1, nz)
    zp = wrap(z + 1, nz)
    f0 = f[0, n]
    f1 = arriving(f, solid, n, xm + nx * (y + ny * z), 1, 2)
    f2 = arriving(f, solid, n, xp + nx * (y + ny * z), 2, 1)
    f3 = arriving(f, solid, n, x + nx * (ym + ny * z), 3, 4)
    f4 = arriving(f, solid, n, x + nx * (yp + ny * z), 4, 3)
    f5 = arriving(f, solid, n, x + nx * (y + ny * zm), 5, 6)
    f6 = arriving(f, solid, n, x + nx * (y + ny * zp), 6, 5)
    f7 = arriving(f, solid, n, xm + nx * (ym + ny * z), 7, 8)
    f8 = arriving(f, solid, n, xp + nx * (yp + ny * z), 8, 7)
    f9 = arriving(f, solid, n, xm + nx * (yp + ny * z), 9, 10)
    f10 = arriving(f, solid, n, xp + nx * (ym + ny * z), 10, 9)
    f11 = arriving(f, solid, n, xm + nx * (y + ny * zm), 11, 12)
    f12 = arriving(f, solid, n, xp + nx * (y + ny * zp), 12, 11)
    f13 = arriving(f, solid, n, xm + nx * (y + ny * zp), 13, 14)
    f14 = arriving(f, solid, n, xp + nx * (y + ny * zm), 14, 13)
    f15 = arriving(f, solid, n, x + nx * (ym + ny * zm), 15, 16)
    f16 = arriving(f, solid, n, x + nx * (yp + ny * zp), 16, 15)
    f17 = arriving(f, solid, n, x + nx * (ym + ny * zp), 17, 18)
    f18 = arriving(f, solid, n, x + nx * (yp + ny * zm), 18, 17)
    rho = f0 + f1 + f2 + f3 + f4 + f5 + f6 + f7 + f8 + f9 + f10 + f11 + f12 + f13 + f14 + f15 + f16 + f17 + f18
    jx = f1 - f2 + f7 - f8 + f9 - f10 + f11 - f12 + f13 - f14
    jy = f3 - f4 + f7 - f8 - f9 + f10 + f15 - f16 + f17 - f18
    jz = f5 - f6 + f11 - f12 - f13 + f14 + f15 - f16 - f17 + f18
    ux = jx + 0.5 * g[0]
    uy = jy + 0.5 * g[1]
    uz = jz + 0.5 * g[2]
    gx = g[0]
    gy = g[1]
    gz = g[2]
    kf = (1.0 - 0.5 * omega_m) * 3.0
    f_out[0, n] = f0 - omega_p * (f0 - W0 * rho)
    collide_pair(f_out, n, 1, 2, f1, f2, W1, ux, gx, rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 3, 4, f3, f4, W1, uy, gy, rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 5, 6, f5, f6, W1, uz, gz, rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 7, 8, f7, f8, W2, (ux + uy), (gx + gy), rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 9, 10, f9, f10, W2, (ux - uy), (gx - gy), rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 11, 12, f11, f12, W2, (ux + uz), (gx + gz), rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 13, 14, f13, f14, W2, (ux - uz), (gx - gz), rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 15, 16, f15, f16, W2, (uy + uz), (gy + gz), rho, omega_p, omega_m, kf)
    collide_pair(f_out, n, 17, 18, f17, f18, W2, (uy - uz), (gy - gz), rho, omega_p, omega_m, kf)
