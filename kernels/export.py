"""Signed distance of the solid on a node grid, for surface meshes and voxel volumes (export).

Grid units: the node spacing is 1 and node (i, j, k) sits at the point (i, j, k); the host maps
metres to grid units (``warpfiber.export.grid``). Every solid is a capsule (a segment a–b swept by
a sphere of radius r; a sphere is a capsule with a == b), so fibres become the smooth tubes they
are, not bead chains. The field is the union (minimum) of the capsules' signed distances, exact
within ``band`` of the surface and clamped to ``band`` farther out (marching cubes and the
inside/outside test need nothing more). float32: grid coordinates stay below ~1e5, so rounding is
below 1e-2 of a node spacing.
"""

import warp as wp

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.func
def capsule_sdf(p: wp.vec3, a: wp.vec3, b: wp.vec3, r: float):
    """Signed distance (grid units) from point p to the capsule a–b of radius r (negative inside)."""
    ab = b - a
    l2 = wp.dot(ab, ab)
    t = float(0.0)
    if l2 > 0.0:
        t = wp.clamp(wp.dot(p - a, ab) / l2, 0.0, 1.0)
    return wp.length(p - (a + t * ab)) - r


@wp.kernel
def splat_capsules(a: wp.array(dtype=wp.vec3), b: wp.array(dtype=wp.vec3), r: wp.array(dtype=float),
                   ids: wp.array(dtype=wp.int32), k0: int, nk: int, nj: int, ni: int, band: float,
                   field: wp.array3d(dtype=float)):
    """One thread per capsule ``ids[t]``: lower ``field[k - k0, j, i]`` (slab of node layers
    k0 … k0+nk−1, shape nk×nj×ni) to the capsule's signed distance at every node of its bounding
    box where that distance is below ``band``. Minimum is order-independent, so the result does not
    depend on thread scheduling (bit-identical on CPU and GPU)."""
    t = wp.tid()
    c = ids[t]
    pa = a[c]
    pb = b[c]
    rc = r[c]
    ext = rc + band
    lo = wp.min(pa, pb)
    hi = wp.max(pa, pb)
    i0 = wp.max(int(wp.ceil(lo[0] - ext)), 0)
    i1 = wp.min(int(wp.floor(hi[0] + ext)), ni - 1)
    j0 = wp.max(int(wp.ceil(lo[1] - ext)), 0)
    j1 = wp.min(int(wp.floor(hi[1] + ext)), nj - 1)
    kk0 = wp.max(int(wp.ceil(lo[2] - ext)), k0)
    kk1 = wp.min(int(wp.floor(hi[2] + ext)), k0 + nk - 1)
    for k in range(kk0, kk1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                d = capsule_sdf(wp.vec3(float(i), float(j), float(k)), pa, pb, rc)
                if d < band:
                    wp.atomic_min(field, k - k0, j, i, d)


@wp.kernel
def close_field(field: wp.array3d(dtype=float), k0: int, box_lo: wp.vec3, box_hi: wp.vec3,
                substrate_top: float, with_solids: int, eps: float):
    """Per row (k, j) of a slab, over i: union with the substrate (solid below grid height
    ``substrate_top``, when ``substrate_top`` > −1e29), intersect with the export box (so the
    surface is closed by flat caps on the box faces), and push values off the iso-level by ``eps``
    (a node exactly on the surface would give marching cubes zero-area triangles).
    ``with_solids = 0`` ignores the splatted values (the substrate alone, a separate solid).
    A thread per row, not per node: on the CPU the per-thread cost would dominate."""
    k, j = wp.tid()
    y = float(j)
    z = float(k + k0)
    yz = wp.max(wp.max(box_lo[1] - y, y - box_hi[1]), wp.max(box_lo[2] - z, z - box_hi[2]))
    if substrate_top > -1.0e29:
        sub = z - substrate_top
    else:
        sub = float(1.0e30)
    for i in range(field.shape[2]):
        x = float(i)
        f = field[k, j, i]
        if with_solids == 0:
            f = float(1.0e30)
        f = wp.max(wp.min(f, sub), wp.max(wp.max(box_lo[0] - x, x - box_hi[0]), yz))
        if wp.abs(f) < eps:
            f = eps
        field[k, j, i] = f
