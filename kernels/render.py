"""Ray casting against capsules in a Warp BVH (``warpfiber render``).

Every solid is a capsule a–b of radius r (a sphere when a == b), in µm: the quartic products of the
capsule test would underflow float32 in metres. One thread per pixel casts one ray (origin,
direction), walks the BVH's candidates, keeps the nearest exact hit and writes its distance t (µm,
−1 for a miss), the primitive's index and the unit normal there.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def ray_sphere(ro: wp.vec3, rd: wp.vec3, c: wp.vec3, r: float):
    """Nearest t ≥ 0 at which ro + t rd (|rd| = 1) enters the sphere, or −1."""
    oc = ro - c
    b = wp.dot(oc, rd)
    h = b * b - (wp.dot(oc, oc) - r * r)
    if h < 0.0:
        return -1.0
    t = -b - wp.sqrt(h)
    if t < 0.0:
        return -1.0
    return t


@wp.func
def ray_capsule(ro: wp.vec3, rd: wp.vec3, pa: wp.vec3, pb: wp.vec3, r: float):
    """Nearest t ≥ 0 at which ro + t rd (|rd| = 1) enters the capsule pa–pb of radius r, or −1: the
    cylinder's side where it is hit between the ends, else the nearer end sphere."""
    ba = pb - pa
    baba = wp.dot(ba, ba)
    if baba < 1.0e-10 * r * r:
        return ray_sphere(ro, rd, pa, r)
    oa = ro - pa
    bard = wp.dot(ba, rd)
    baoa = wp.dot(ba, oa)
    rdoa = wp.dot(rd, oa)
    oaoa = wp.dot(oa, oa)
    a = baba - bard * bard
    b = baba * rdoa - baoa * bard
    c = baba * oaoa - baoa * baoa - r * r * baba
    if a > 1.0e-12 * baba:
        h = b * b - a * c
        if h < 0.0:
            return -1.0
        t = (-b - wp.sqrt(h)) / a
        y = baoa + t * bard
        if y > 0.0 and y < baba and t >= 0.0:
            return t
    # the ray misses the side between the ends (or runs along the axis): the end spheres
    ta = ray_sphere(ro, rd, pa, r)
    tb = ray_sphere(ro, rd, pb, r)
    if ta < 0.0:
        return tb
    if tb < 0.0:
        return ta
    return wp.min(ta, tb)


@wp.func
def capsule_normal(p: wp.vec3, pa: wp.vec3, pb: wp.vec3):
    ba = pb - pa
    baba = wp.dot(ba, ba)
    s = float(0.0)
    if baba > 0.0:
        s = wp.clamp(wp.dot(p - pa, ba) / baba, 0.0, 1.0)
    return wp.normalize(p - (pa + s * ba))


@wp.kernel
def cast_rays(bvh: wp.uint64, a: wp.array(dtype=wp.vec3), b: wp.array(dtype=wp.vec3), r: wp.array(dtype=float),
              origin: wp.array(dtype=wp.vec3), direction: wp.array(dtype=wp.vec3), t_max: float,
              t_out: wp.array(dtype=float), hit_out: wp.array(dtype=int), normal_out: wp.array(dtype=wp.vec3)):
    """One ray per thread: the nearest capsule it enters before ``t_max`` (µm)."""
    k = wp.tid()
    ro = origin[k]
    rd = direction[k]
    best = t_max
    hit = int(-1)
    q = wp.bvh_query_ray(bvh, ro, rd)
    i = int(0)
    while wp.bvh_query_next(q, i, best):
        t = ray_capsule(ro, rd, a[i], b[i], r[i])
        if t >= 0.0 and t < best:
            best = t
            hit = i
    hit_out[k] = hit
    if hit < 0:
        t_out[k] = -1.0
        normal_out[k] = wp.vec3()
    else:
        t_out[k] = best
        normal_out[k] = capsule_normal(ro + best * rd, a[hit], b[hit])


@wp.kernel
def section_hits(bvh: wp.uint64, a: wp.array(dtype=wp.vec3), b: wp.array(dtype=wp.vec3), r: wp.array(dtype=float),
                 points: wp.array(dtype=wp.vec3), hit_out: wp.array(dtype=int)):
    """One point per thread: the index of a capsule containing it (the lowest), or −1."""
    k = wp.tid()
    p = points[k]
    q = wp.bvh_query_aabb(bvh, p, p)
    i = int(0)
    hit = int(-1)
    while wp.bvh_query_next(q, i):
        ba = b[i] - a[i]
        baba = wp.dot(ba, ba)
        s = float(0.0)
        if baba > 0.0:
            s = wp.clamp(wp.dot(p - a[i], ba) / baba, 0.0, 1.0)
        if wp.length(p - (a[i] + s * ba)) <= r[i]:
            if hit < 0 or i < hit:
                hit = i
    hit_out[k] = hit
