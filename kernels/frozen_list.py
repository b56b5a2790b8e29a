"""The frozen-neighbour (Verlet) list: for every mobile bead, the frozen elements the contact
kernel's hash-grid query would offer it, gathered once a frame within the query radius plus a
margin, so that a step reads a short list instead of walking the grid's cells.

An entry is ``9 k + m``: frozen element k, found from periodic image m of the bead (0..8,
:func:`~.periodic.image_ok`). The list is only an accelerator: ``project_contacts`` reads it for a
bead only while that bead is within the margin of where the list was built and in the same periodic
cell, and walks the grid otherwise (or when the bead's list overflowed), so a step sees exactly the
elements, in exactly the order, that the grid walk gives it: the same floating-point result.

Why the order is the grid's: Warp's hash-grid query visits the cells of its box in (z, y, x)
lexicographic order and a cell's points in their sorted order; a larger box around the same point
contains the smaller one's cells in the same relative order, so the grid walk at the list radius,
filtered to the query radius later, offers the same elements in the same order per image.
"""

import warp as wp

from .periodic import append_capped, neighbour_loops, wrap_xy

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.struct
class FrozenList:
    """The list as the contact kernel reads it: entries ``nbr[i, :cnt[i]]`` (``9 k + m``), the bead
    positions ``xb`` (m, (n,) vec3d) it was built from, the squared margin ``margin2`` (m²; a bead
    that moved further reads the grid instead) and ``on`` (0: no list, every bead walks the grid)."""

    nbr: wp.array2d(dtype=wp.int32)
    cnt: wp.array(dtype=wp.int32)
    xb: wp.array(dtype=wp.vec3d)
    margin2: wp.float64
    on: int


@wp.struct
class ListBuild:
    """What :func:`list_entry` reads: bead i, its wrapped position q (m), the squared list radius (m²),
    the domain (m) and the entries it writes."""

    i: int
    q: wp.vec3d
    r2: wp.float64
    lx: wp.float64
    ly: wp.float64
    nbr: wp.array2d(dtype=wp.int32)


@wp.func(inline=True)
def list_entry(count: int, c: ListBuild, k: int, qs: wp.vec3d, dw: wp.vec3d):
    """Record element k, offered from image qs of the bead, if within the list radius; ``count`` is
    the true count, written entries stop at the capacity."""
    if wp.dot(dw, dw) <= c.r2:
        sx = int(wp.round((qs[0] - c.q[0]) / c.lx)) + 1
        sy = int(wp.round((qs[1] - c.q[1]) / c.ly)) + 1
        count = append_capped(c.nbr, c.i, count, k * 9 + sx * 3 + sy)
    return count


list_grid, _list_brute = neighbour_loops(list_entry)


@wp.kernel
def build_frozen_list(
    x: wp.array(dtype=wp.vec3d), chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32),
    grid: wp.uint64, fz_w: wp.array(dtype=wp.vec3d), list_radius: wp.float64, lx: wp.float64, ly: wp.float64,
    nbr: wp.array2d(dtype=wp.int32), cnt: wp.array(dtype=wp.int32), xb: wp.array(dtype=wp.vec3d),
):
    """Per mobile bead i (m positions ``x``): the frozen elements whose first bead (wrapped, ``fz_w``,
    in the hash ``grid``) lies within ``list_radius`` (m) of an image of bead i, in the grid walk's
    order. ``cnt[i]`` is the true count even past the capacity ``nbr.shape[1]`` (such a bead then
    walks the grid every step until the host grows the list); ``xb[i]`` = x[i]. Idle chains get
    empty lists."""
    i = wp.tid()
    xb[i] = x[i]
    count = int(0)
    if chain_on[chain[i]] != 0:
        c = ListBuild()
        c.i = i
        c.q = wrap_xy(x[i], lx, ly)
        c.r2 = list_radius * list_radius
        c.lx = lx
        c.ly = ly
        c.nbr = nbr
        count = list_grid(count, c, grid, fz_w, c.q, list_radius, lx, ly)
    cnt[i] = count


@wp.func
def list_valid(fl: FrozenList, i: int, xi: wp.vec3d, lx: wp.float64, ly: wp.float64):
    """Whether bead i (at ``xi``, m) may read its list: a list is on, it did not overflow, and the
    bead is within the margin of where it was built and in the same periodic cell (the images m of
    its entries are those of that cell)."""
    ok = fl.on == 1
    if ok:
        ok = fl.cnt[i] <= fl.nbr.shape[1]
    if ok:
        b = fl.xb[i]
        d = xi - b
        ok = (wp.dot(d, d) <= fl.margin2 and wp.floor(xi[0] / lx) == wp.floor(b[0] / lx)
              and wp.floor(xi[1] / ly) == wp.floor(b[1] / ly))
    return ok
