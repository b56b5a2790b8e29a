"""The frozen deposit: how a fibre that came to rest joins it (layout: :mod:`.contact`)."""

import warp as wp

from .periodic import wrap_xy

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.kernel
def freeze_chain(
    x: wp.array(dtype=wp.vec3d), first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
    radius: wp.array(dtype=wp.float64), body0: int, src: int, offset: int, lx: wp.float64, ly: wp.float64,
    fz_x: wp.array(dtype=wp.vec3d), fz_w: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32),
    fz_r: wp.array(dtype=wp.float64), fz_body: wp.array(dtype=wp.int32),
):
    """Append mobile bead i = ``src + tid`` (whole chains, laid out contiguously) to the frozen
    deposit at ``offset + tid``, as body ``body0``.

    Each chain is shifted by a whole number of periods so that its first bead lies in the domain
    (the chain itself stays continuous); ``fz_w`` gets the wrapped copy for the hash grid.
    """
    t = wp.tid()
    i = src + t
    x0 = x[first[i]]
    shift = wp.vec3d(lx * wp.floor(x0[0] / lx), ly * wp.floor(x0[1] / ly), wp.float64(0.0))
    k = offset + t
    fz_x[k] = x[i] - shift
    fz_w[k] = wrap_xy(x[i], lx, ly)
    fz_r[k] = radius[i]
    if i < last[i]:
        fz_next[k] = k + 1
    else:
        fz_next[k] = -1
    fz_body[k] = body0
