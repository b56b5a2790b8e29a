"""The one place that knows the domain is periodic in x and y (sizes lx, ly, m).

Points are folded into [0, lx) × [0, ly) (:func:`wrap_xy`, :func:`wrap_points`); displacements take
the minimum image (:func:`min_image`); a hash-grid query reaches across the boundary by querying the
periodic images of the point that reach into the domain (:func:`image_ok`, :func:`image_shift`).
:func:`neighbour_loops` writes that query once, with its brute-force twin (the test oracle), for any
interaction passed in as an ``action``.
"""

from typing import Any

import warp as wp

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.func
def wrap_xy(p: wp.vec3d, lx: wp.float64, ly: wp.float64):
    """Position folded into [0, lx) × [0, ly) (z unchanged)."""
    return wp.vec3d(p[0] - lx * wp.floor(p[0] / lx), p[1] - ly * wp.floor(p[1] / ly), p[2])


@wp.func
def image_needed(q: wp.float64, s: int, radius: wp.float64, size: wp.float64):
    """Whether the periodic image q + s·size of a query coordinate reaches into [0, size)."""
    ok = True
    if s == 1:
        ok = q < radius
    elif s == -1:
        ok = q >= size - radius
    return ok


@wp.func
def image_ok(q: wp.vec3d, m: int, radius: wp.float64, lx: wp.float64, ly: wp.float64):
    """Whether periodic image m (0..8: shifts (m // 3 − 1, m % 3 − 1) periods) of a query point
    ``q`` in the domain reaches into [0, lx) × [0, ly) within ``radius``."""
    return image_needed(q[0], m // 3 - 1, radius, lx) and image_needed(q[1], m % 3 - 1, radius, ly)


@wp.func
def image_shift(m: int, lx: wp.float64, ly: wp.float64):
    """The in-plane shift (m) of periodic image m (see :func:`image_ok`)."""
    return wp.vec3d(wp.float64(m // 3 - 1) * lx, wp.float64(m % 3 - 1) * ly, wp.float64(0.0))


@wp.func
def min_image(d: wp.vec3d, lx: wp.float64, ly: wp.float64):
    """Minimum-image displacement of ``d`` (m) in a domain periodic in x and y (sizes lx, ly in m)."""
    return wp.vec3d(d[0] - lx * wp.round(d[0] / lx), d[1] - ly * wp.round(d[1] / ly), d[2])


@wp.kernel
def wrap_points(x: wp.array(dtype=wp.vec3d), lx: wp.float64, ly: wp.float64, out: wp.array(dtype=wp.vec3d)):
    """out = x folded into the domain in plane (the hash grid's points)."""
    i = wp.tid()
    out[i] = wrap_xy(x[i], lx, ly)


@wp.func
def append_capped(nbr: wp.array2d(dtype=wp.int32), i: int, count: int, value: int):
    """Append ``value`` to row i of a fixed-capacity list (``nbr`` (n, capacity)) holding ``count``
    entries; returns the true count, counting past the capacity where nothing more is written (the
    host grows the list and builds again: never a silent truncation)."""
    if count < nbr.shape[1]:
        nbr[i, count] = value
    return count + 1


def neighbour_loops(action):
    """The periodic neighbour query, written once: two ``@wp.func`` that call
    ``acc = action(acc, ctx, k, qs, dw)`` for candidate points ``k`` of ``pos`` near a query point
    ``q`` (in the domain, m), ``dw`` being the displacement of point k from ``qs`` (m), the image of
    ``q`` it was found from, so that ``q``'s neighbour sits at ``qs + dw`` in the frame of the image:

    - ``grid_each(acc, ctx, grid, pos, q, radius, lx, ly)``: candidates from the hash ``grid`` built
      over ``pos`` (wrapped into the domain), queried within ``radius`` at every periodic image of
      ``q`` that reaches into the domain (:func:`image_ok`); ``dw = pos[k] − qs``. The grid returns
      whole cells, so the action filters by distance itself.
    - ``brute_each(acc, ctx, k0, k1, pos, q, lx, ly)``: every point k in [k0, k1), ``qs = q`` and
      ``dw`` the minimum image of ``pos[k] − q``: the brute-force twin, the test oracle.

    ``acc`` and ``ctx`` are any Warp types (a struct of accumulators; a struct of what the action
    reads): the action decides what a neighbour does. A point may be offered from two images when
    ``radius`` exceeds half the domain, which the callers' domain checks exclude.
    """

    @wp.func(inline=True)  # inlined: the ctx struct is then read in place, not copied per candidate
    def grid_each(acc: Any, ctx: Any, grid: wp.uint64, pos: wp.array(dtype=wp.vec3d), q: wp.vec3d,
                  radius: wp.float64, lx: wp.float64, ly: wp.float64):
        for m in range(9):  # the periodic images of q that reach into the domain
            if image_ok(q, m, radius, lx, ly):
                qs = q + image_shift(m, lx, ly)
                query = wp.hash_grid_query(grid, qs, radius)
                k = int(0)
                while wp.hash_grid_query_next(query, k):
                    acc = action(acc, ctx, k, qs, pos[k] - qs)
        return acc

    @wp.func(inline=True)
    def brute_each(acc: Any, ctx: Any, k0: int, k1: int, pos: wp.array(dtype=wp.vec3d), q: wp.vec3d,
                   lx: wp.float64, ly: wp.float64):
        for k in range(k0, k1):
            acc = action(acc, ctx, k, q, min_image(pos[k] - q, lx, ly))
        return acc

    return grid_each, brute_each
