"""The frozen-neighbour (Verlet) list: for every mobile bead, the frozen elements the contact
kernel's hash-grid query would offer it, gathered within the query radius plus a margin (whole at a
frame's start when the deposit or the chains changed, row by row in the step where a row went stale),
so that a step reads a short list instead of walking the grid's cells.

An entry is ``4 (9 k + m) + caps``: frozen element k, found from periodic image m of the bead
(0..8, :func:`~.periodic.image_ok`), and which of the bead's capsules may touch it (bit 0: the
capsule to bead i − 1, or the bead itself if it is a sphere; bit 1: the capsule to i + 1). An
element is listed only where one of the capsules lies within the contact distance plus the margin
of it when the list is built. The list is only an accelerator: ``project_contacts`` reads it for a
bead only while that bead and its chain neighbours are within the margin of where they were when the
bead's row was built (so no capsule got nearer a frozen element by more than the margin) and the
bead is in the same periodic cell. Otherwise it builds that bead's row again where the bead now is
(``relist``; each row keeps its own build positions, ``xb``, ``xb_lo``, ``xb_hi``, so a bead reads and
writes only its own row, also on a GPU) and reads it, or walks the grid (``relist`` off, or the row
overflowed). A step so sees the elements the grid walk gives it, in the same order, less those that
cannot touch, whose tests add nothing: the same floating-point result.

Why the order is the grid's: Warp's hash-grid query visits the cells of its box in (z, y, x)
lexicographic order and a cell's points in their sorted order; a larger box around the same point
contains the smaller one's cells in the same relative order, so the grid walk at the list radius,
filtered to the query radius later, offers the same elements in the same order per image.
"""

import warp as wp

from .laws import CAPS_ALL, bead_reach, capsules_near, in_reach
from .periodic import append_capped, image_shift, neighbour_loops, wrap_xy

#: the largest frozen element index an entry can hold (int32, 36 entries per element)
MAX_ELEMENTS = (2**31 - 1) // 36

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.struct
class FrozenList:
    """The list as the contact kernel reads it: entries ``nbr[i, :cnt[i]]`` (``4 (9 k + m) + caps``);
    where row i was built (m, (n,) vec3d each): bead i at ``xb[i]``, its chain neighbours i − 1 and
    i + 1 at ``xb_lo[i]`` and ``xb_hi[i]`` (bead i's own position at a chain end); the squared margin
    ``margin2`` (m²; a bead that, or whose chain neighbour, moved further has a stale row); ``on`` (0:
    no list, every bead walks the grid); ``relist`` (1: a stale row is built again in the step, at the
    list radius ``radius`` (m) with the capsule filter's ``margin`` (m; negative: no filter); 0: the
    bead walks the grid)."""

    nbr: wp.array2d(dtype=wp.int32)
    cnt: wp.array(dtype=wp.int32)
    xb: wp.array(dtype=wp.vec3d)
    xb_lo: wp.array(dtype=wp.vec3d)
    xb_hi: wp.array(dtype=wp.vec3d)
    margin2: wp.float64
    on: int
    relist: int
    radius: wp.float64
    margin: wp.float64


@wp.struct
class ListBuild:
    """What :func:`list_entry` reads: bead i (chain range f..l, radius ri, m), its wrapped position q
    (m), the squared list radius (m²), the capsule filter's margin (m; negative: every capsule listed,
    the reference) and ``reach`` (m: the bead's capsules lie within reach − margin of it, :func:`~.laws.bead_reach`), the domain (m), the bead positions, the frozen elements and the entries it writes."""

    i: int
    f: int
    l: int
    ri: wp.float64
    q: wp.vec3d
    r2: wp.float64
    margin: wp.float64
    reach: wp.float64
    lx: wp.float64
    ly: wp.float64
    x: wp.array(dtype=wp.vec3d)
    fz_x: wp.array(dtype=wp.vec3d)
    fz_next: wp.array(dtype=wp.int32)
    fz_r: wp.array(dtype=wp.float64)
    nbr: wp.array2d(dtype=wp.int32)


@wp.func
def frozen_axis(k: int, fz_x: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32)):
    """Frozen element k's axis (m): from its bead to the next bead of its fibre; zero for a sphere
    (the element layout: kernels/contact.py)."""
    kn = fz_next[k]
    if kn >= 0:
        return fz_x[kn] - fz_x[k]
    return wp.vec3d()


@wp.func
def frozen_caps(c: ListBuild, k: int, dw: wp.vec3d):
    """Which of bead c.i's capsules (bits, module docstring) lie within the contact distance plus the
    margin of frozen element k, whose first bead is at ``dw`` (m) from the bead's image, placed as the
    contact kernel places it; CAPS_ALL without a filter."""
    if c.margin < wp.float64(0.0):
        return CAPS_ALL
    axis = frozen_axis(k, c.fz_x, c.fz_next)
    if not in_reach(dw + wp.float64(0.5) * axis, c.reach, axis, c.fz_r[k]):
        return 0  # the cheap bound: no capsule within the margin
    p0 = c.x[c.i] + dw
    return capsules_near(c.x, c.i, c.f, c.l, p0, p0 + axis, c.ri + c.fz_r[k], c.margin)


@wp.func(inline=True)
def list_entry(count: int, c: ListBuild, k: int, qs: wp.vec3d, dw: wp.vec3d):
    """Record element k, offered from image qs of the bead, if within the list radius and one of the
    bead's capsules may reach it (:func:`frozen_caps`); ``count`` is the true count, written entries
    stop at the capacity."""
    if wp.dot(dw, dw) <= c.r2:
        caps = frozen_caps(c, k, dw)
        if caps != 0:
            sx = int(wp.round((qs[0] - c.q[0]) / c.lx)) + 1
            sy = int(wp.round((qs[1] - c.q[1]) / c.ly)) + 1
            count = append_capped(c.nbr, c.i, count, 4 * (k * 9 + sx * 3 + sy) + caps)
    return count


list_grid, _list_brute = neighbour_loops(list_entry)


@wp.func
def build_row(i: int, f: int, l: int, ri: wp.float64, x: wp.array(dtype=wp.vec3d), grid: wp.uint64,
              fz_w: wp.array(dtype=wp.vec3d), fz_x: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32),
              fz_r: wp.array(dtype=wp.float64), list_radius: wp.float64, margin: wp.float64, lx: wp.float64,
              ly: wp.float64, nbr: wp.array2d(dtype=wp.int32), xb: wp.array(dtype=wp.vec3d),
              xb_lo: wp.array(dtype=wp.vec3d), xb_hi: wp.array(dtype=wp.vec3d)):
    """Row i of the list (bead i of chain range f..l, radius ri, m) at the positions ``x`` (m): its entries
    in ``nbr[i]`` (:func:`list_entry`, the grid walk's order) and where bead i and its chain neighbours
    are in ``xb[i]``, ``xb_lo[i]``, ``xb_hi[i]``; returns the true count (past the capacity too)."""
    c = ListBuild()
    c.i = i
    c.f = f
    c.l = l
    c.ri = ri
    c.q = wrap_xy(x[i], lx, ly)
    c.r2 = list_radius * list_radius
    c.margin = margin
    c.reach = bead_reach(i, f, l, x) + ri + margin
    c.lx = lx
    c.ly = ly
    c.x = x
    c.fz_x = fz_x
    c.fz_next = fz_next
    c.fz_r = fz_r
    c.nbr = nbr
    xb[i] = x[i]
    xb_lo[i] = x[wp.max(f, i - 1)]
    xb_hi[i] = x[wp.min(l, i + 1)]
    return list_grid(int(0), c, grid, fz_w, c.q, list_radius, lx, ly)


@wp.kernel
def build_frozen_list(
    x: wp.array(dtype=wp.vec3d), first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
    radius: wp.array(dtype=wp.float64), chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32),
    grid: wp.uint64, fz_w: wp.array(dtype=wp.vec3d), fz_x: wp.array(dtype=wp.vec3d),
    fz_next: wp.array(dtype=wp.int32), fz_r: wp.array(dtype=wp.float64), list_radius: wp.float64,
    margin: wp.float64, lx: wp.float64, ly: wp.float64,
    nbr: wp.array2d(dtype=wp.int32), cnt: wp.array(dtype=wp.int32), xb: wp.array(dtype=wp.vec3d),
    xb_lo: wp.array(dtype=wp.vec3d), xb_hi: wp.array(dtype=wp.vec3d),
):
    """Per mobile bead i (m positions ``x``, chain ranges ``first``..``last``, radii ``radius``): the
    frozen elements (contact.py's layout) whose first bead (wrapped, ``fz_w``, in the hash ``grid``)
    lies within ``list_radius`` (m) of an image of bead i and that one of its capsules may reach within
    ``margin`` (m; negative: all, CAPS_ALL; :func:`frozen_caps`), in the grid walk's order
    (:func:`build_row`). ``cnt[i]`` is the true count even past the capacity ``nbr.shape[1]`` (such a
    bead then walks the grid every step until the host grows the list). Idle chains get empty lists."""
    i = wp.tid()
    count = int(0)
    if chain_on[chain[i]] != 0:
        count = build_row(i, first[i], last[i], radius[i], x, grid, fz_w, fz_x, fz_next, fz_r, list_radius, margin,
                          lx, ly, nbr, xb, xb_lo, xb_hi)
    else:
        xb[i] = x[i]
        xb_lo[i] = x[i]
        xb_hi[i] = x[i]
    cnt[i] = count


@wp.func
def near_built(fl: FrozenList, x: wp.vec3d, b: wp.vec3d):
    """Whether a bead now at ``x`` is within the list's margin of ``b``, where it was at the row's build (m)."""
    d = x - b
    return wp.dot(d, d) <= fl.margin2


@wp.func
def list_valid(fl: FrozenList, i: int, x: wp.array(dtype=wp.vec3d), f: int, l: int, lx: wp.float64,
               ly: wp.float64):
    """Whether bead i (positions ``x``, m; chain range f..l) may read its row: a list is on, the row did
    not overflow, the bead and its chain neighbours (the other ends of its capsules) are within the
    margin of where they were at the row's build, and the bead is in the same periodic cell (the images
    m of its entries are those of that cell). Reads row i only."""
    ok = fl.on == 1
    if ok:
        ok = fl.cnt[i] <= fl.nbr.shape[1]
    if ok:
        xi = x[i]
        b = fl.xb[i]
        ok = (near_built(fl, xi, b) and wp.floor(xi[0] / lx) == wp.floor(b[0] / lx)
              and wp.floor(xi[1] / ly) == wp.floor(b[1] / ly))
    if ok and i > f:
        ok = near_built(fl, x[i - 1], fl.xb_lo[i])
    if ok and i < l:
        ok = near_built(fl, x[i + 1], fl.xb_hi[i])
    return ok


@wp.func
def entry_element(ent: int):
    """(frozen element k, periodic image m, caps) of a list entry (module docstring)."""
    e = ent // 4
    k = e // 9
    return wp.vec3i(k, e - 9 * k, ent - 4 * e)
