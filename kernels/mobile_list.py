"""The mobile contact (Verlet) list: the segments of fibres in flight near each mobile bead (a curl
meeting itself, fibres in flight together), rebuilt every frame.

An entry is ``4 j + caps``: segment j–j+1, and which of bead i's capsules may reach it within the
frame (bit 0: the capsule to i − 1, or the bead itself if it is a sphere; bit 1: the capsule to
i + 1). A capsule is listed only if it is within the contact distance plus the margin of the segment
when the list is built: while no bead moves more than margin/2 relative to the others (the list's
stale check), no distance between points of two segments shrinks by more than the margin, so a
capsule left out could not have touched, and a test that finds no contact adds nothing. The filter
changes the cost, never the result (tests/test_curly.py, tests/test_frozen_list.py): at an arrival's
margin a settling curl's bead lists ~12 segments by their first bead and ~8 within a capsule's reach
(pcl-curly-mat, docs/performance.md).
"""

import warp as wp

from .laws import CAPS_ALL, bead_reach, capsules_near, in_reach
from .periodic import append_capped, min_image, neighbour_loops

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.func
def mobile_candidate(i: int, j: int, first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
                     chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32), band: int):
    """Whether segment j–j+1 may be listed for bead i: j starts a segment of an active chain,
    and in bead i's own chain shares no segment with bead i nor borders one (j ∉ [i − 3, i + 2]),
    nor lies in the ``band`` segments beyond those on either side (j ∉ [i − 3 − band, i + 2 + band]:
    the contact kernel proves those cannot touch at every step instead, :func:`~.contact.band_clear`).
    (Who yields to whom is decided per contact: :func:`mobile_share`.)"""
    ok = j < last[j] and chain_on[chain[j]] != 0
    if ok and first[j] == first[i]:
        ok = j < i - 3 - band or j > i + 2 + band
    return ok


@wp.struct
class MobileQuery:
    """Bead i (chain range f..l, radius ri, m), the own-chain band left out (:func:`mobile_candidate`), the
    squared list radius (m²), the capsule filter's
    margin (m; negative: every capsule listed, the reference), ``reach`` (m: the bead's capsules lie within
    reach − margin of it, :func:`~.laws.bead_reach`), the domain (m) and the arrays
    :func:`mobile_neighbour` reads and writes."""

    i: int
    f: int
    l: int
    band: int
    ri: wp.float64
    r2: wp.float64
    margin: wp.float64
    reach: wp.float64
    lx: wp.float64
    ly: wp.float64
    x: wp.array(dtype=wp.vec3d)
    radius: wp.array(dtype=wp.float64)
    first: wp.array(dtype=wp.int32)
    last: wp.array(dtype=wp.int32)
    chain: wp.array(dtype=wp.int32)
    chain_on: wp.array(dtype=wp.int32)
    nbr: wp.array2d(dtype=wp.int32)


@wp.func
def mobile_caps(c: MobileQuery, j: int):
    """Which of bead c.i's capsules (bits, module docstring) are within the contact distance plus
    the margin of segment j–j+1 (minimum image, as the contact kernel places it); CAPS_ALL without a filter."""
    if c.margin < wp.float64(0.0):
        return CAPS_ALL
    x = c.x
    xi = x[c.i]
    d = min_image(x[j] - xi, c.lx, c.ly)
    s = x[j + 1] - x[j]
    if not in_reach(d + wp.float64(0.5) * s, c.reach, s, c.radius[j]):
        return 0  # the cheap bound: no capsule within the margin
    p0 = xi + d
    return capsules_near(x, c.i, c.f, c.l, p0, p0 + s, c.ri + c.radius[j], c.margin)


@wp.func(inline=True)
def mobile_neighbour(count: int, c: MobileQuery, j: int, qs: wp.vec3d, dw: wp.vec3d):
    """List segment j–j+1 for bead i (entry ``4 j + caps``) if its first bead is within the list
    radius, it may be listed (:func:`mobile_candidate`) and one of bead i's capsules may reach it
    (:func:`mobile_caps`); ``count`` is the true count, written entries stop at the capacity."""
    if wp.dot(dw, dw) <= c.r2 and mobile_candidate(c.i, j, c.first, c.last, c.chain, c.chain_on, c.band):
        caps = mobile_caps(c, j)
        if caps != 0:
            count = append_capped(c.nbr, c.i, count, 4 * j + caps)
    return count


mobile_grid, mobile_brute = neighbour_loops(mobile_neighbour)


@wp.kernel
def build_mobile_list(
    x: wp.array(dtype=wp.vec3d), xw: wp.array(dtype=wp.vec3d), first: wp.array(dtype=wp.int32),
    last: wp.array(dtype=wp.int32), chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32),
    radius: wp.array(dtype=wp.float64), grid: wp.uint64, use_grid: int, list_radius: wp.float64,
    margin: wp.float64, n: int, lx: wp.float64, ly: wp.float64, band: int,
    nbr: wp.array2d(dtype=wp.int32), cnt: wp.array(dtype=wp.int32),
):
    """The mobile contact (Verlet) list: ``nbr[i, :cnt[i]]`` = the entries ``4 j + caps`` of the
    segments j–j+1 (see :func:`mobile_candidate`) whose first bead lies within ``list_radius`` (m,
    minimum image) of bead i and that one of its capsules may reach within ``margin`` (m; negative:
    all of them, CAPS_ALL; :func:`mobile_caps`). ``x`` (m) are the positions, ``radius`` (m) the bead
    radii. Candidates from the hash grid over the wrapped positions ``xw`` at the periodic
    images of bead i that reach into the domain (``use_grid`` = 1), or from a loop over all ``n``
    mobile beads (0, the test oracle): the same list, sorted by j. ``band`` own-chain segments beyond the
    bonded ones on either side are left out (0: none; :func:`mobile_candidate`). ``cnt[i]`` is the true
    count even where it exceeds the capacity ``nbr.shape[1]`` (the host then grows it and builds
    again: never a silent truncation). Idle chains get empty lists."""
    i = wp.tid()
    count = int(0)
    if chain_on[chain[i]] != 0:
        cap = nbr.shape[1]
        c = MobileQuery()
        c.i = i
        c.f = first[i]
        c.l = last[i]
        c.band = band
        c.ri = radius[i]
        c.r2 = list_radius * list_radius
        c.margin = margin
        c.reach = bead_reach(i, c.f, c.l, x) + c.ri + margin
        c.lx = lx
        c.ly = ly
        c.x = x
        c.radius = radius
        c.first = first
        c.last = last
        c.chain = chain
        c.chain_on = chain_on
        c.nbr = nbr
        if use_grid == 1:
            count = mobile_grid(count, c, grid, xw, xw[i], list_radius, lx, ly)
        else:
            count = mobile_brute(count, c, 0, n, xw, xw[i], lx, ly)
        # ascending order (insertion sort): the contact sums then add up in the same order on
        # both search paths and on every device
        for a in range(1, wp.min(count, cap)):
            key = nbr[i, a]
            b = a - 1
            while b >= 0 and nbr[i, b] > key:
                nbr[i, b + 1] = nbr[i, b]
                b -= 1
            nbr[i, b + 1] = key
    cnt[i] = count
