"""Pictures of what was built: ray-cast images of a mat, a dust cake or a jet (``warpfiber render``,
``wf.render``; docs/render.md).

Straight from the primitives (fibre segments as capsules, spacer and dust spheres, the jet's last
path), cast in Warp against a BVH, one code path on the CPU and the GPU. Views:
- ``top``: orthographic from above over exactly the periodic tile (pixel = tile width / width; the
  periodic images of every solid fill it, so the picture tiles seamlessly);
- ``side``: orthographic along +y over the tile's x extent;
- ``oblique``: a perspective view from 35° above the tile, like an SEM tilt (each solid once, by the
  tile its segment's midpoint lies in);
- ``section``: the cross-section at ``section_um`` height (default half the thickness).
Shading: Lambert from a light above-left, an ambient term, and a depth cue (deeper hits darker), so a
top view reads as depth. Colours: ``fiber`` (one per fibre or body), ``height`` (of the hit), ``kind``
(fibres, spacers, dust), ``diameter``. The image is RGBA, alpha 0 where no solid is hit.
"""

from __future__ import annotations

import math
import struct
import time
import zlib
from pathlib import Path

import numpy as np

from .errors import BadInputError

VIEWS = ("top", "oblique", "side", "section")
COLOR_BY = ("fiber", "height", "kind", "diameter")
MAX_PIXELS = 16384
KIND_RGB = {1: (0.80, 0.84, 0.92), 2: (0.95, 0.62, 0.25), 3: (0.62, 0.48, 0.36), 5: (0.30, 0.55, 0.85)}


class RenderedImage(np.ndarray):
    """An (H, W, 4) uint8 RGBA array that shows itself in a notebook (``_repr_png_``) and carries
    ``info`` (view, timings, primitive count) and ``body_ids`` (H, W): the body (fibre, spacer, dust
    body) seen at each pixel, −1 where none."""

    info: dict = {}
    body_ids = None

    def _repr_png_(self):
        return png_bytes(np.asarray(self))

    def save(self, path):
        write_png(path, np.asarray(self))
        return Path(path)


def png_bytes(rgba: np.ndarray) -> bytes:
    """A PNG (8-bit RGBA, no interlace) of ``rgba`` (H, W, 4) uint8."""
    h, w = rgba.shape[:2]
    raw = b"".join(b"\x00" + np.ascontiguousarray(rgba[j]).tobytes() for j in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def write_png(path, rgba: np.ndarray) -> None:
    from .results import atomic_write_via

    data = png_bytes(rgba)
    atomic_write_via(path, lambda tmp: Path(tmp).write_bytes(data))


def _primitives(result):
    """(a, b, r (m), label, body, domain (Lx, Ly) or None, kind) of a mat/dust/process or jet result."""
    kind = result.summary.get("kind")
    if kind == "jet":
        if "jet/snapshots/offsets" not in result.arrays or len(result["jet/snapshots/offsets"]) < 2:
            raise BadInputError("the jet result holds no path snapshot to render", file=str(result.path or "result"))
        off = np.asarray(result["jet/snapshots/offsets"])
        x = np.asarray(result["jet/snapshots/position_m"], dtype=np.float64)[off[-2]:off[-1]]
        rr = np.asarray(result["jet/snapshots/radius_m"], dtype=np.float64)[off[-2]:off[-1]]
        if len(x) < 2:
            raise BadInputError("the jet's last snapshot has fewer than two beads", file=str(result.path or "result"))
        span = float(np.ptp(x, axis=0).max()) or 1e-3
        r = np.maximum(0.5 * (rr[:-1] + rr[1:]), span / 200.0)  # a µm jet over cm would be invisible
        n = len(x) - 1
        return x[:-1], x[1:], r, np.full(n, 5, np.int8), np.zeros(n, np.int64), None, kind
    from .export.solids import from_result

    s = from_result(result)
    return s.a, s.b, s.r, s.label, s.body, s.domain, kind


def _colormap(v: np.ndarray) -> np.ndarray:
    """viridis-like ramp for v in [0, 1] (no matplotlib needed): (N, 3) floats."""
    stops = np.array([[0.267, 0.005, 0.329], [0.230, 0.322, 0.546], [0.128, 0.567, 0.551],
                      [0.369, 0.789, 0.383], [0.993, 0.906, 0.144]])
    v = np.clip(v, 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(v.astype(int), len(stops) - 2)
    f = (v - i)[:, None]
    return stops[i] * (1 - f) + stops[i + 1] * f


def _body_colours(body: np.ndarray) -> np.ndarray:
    """A distinct, stable colour per body id (golden-ratio hues, two lightness levels)."""
    h = (body.astype(np.float64) * 0.6180339887498949) % 1.0
    v = 0.75 + 0.2 * ((body // 7) % 2)
    s = 0.55
    c = v * s
    hp = h * 6.0
    xx = c * (1 - np.abs(hp % 2 - 1))
    z = np.zeros_like(h)
    k = hp.astype(int) % 6
    rgb = np.select([k[:, None] == j for j in range(6)],
                    [np.stack(t, 1) for t in ((c, xx, z), (xx, c, z), (z, c, xx), (z, xx, c), (xx, z, c), (c, z, xx))])
    return rgb + (v - c)[:, None]


def _parse_box(box_um):
    if box_um is None:
        return None
    vals = [float(v) for v in box_um]
    if len(vals) != 6 or not all(math.isfinite(v) for v in vals) or not (vals[3] > vals[0] and vals[4] > vals[1]
                                                                         and vals[5] > vals[2]):
        raise BadInputError(f"the box must be 6 finite numbers x0,y0,z0,x1,y1,z1 (µm) with x1 > x0, y1 > y0, "
                            f"z1 > z0 (got {list(box_um)})", key="--box-um")
    return [v * 1e-6 for v in vals]


def render(obj, view: str = "top", width: int = 1024, height: int | None = None, color_by: str = "fiber",
           box_um=None, section_um: float | None = None, device: str = "auto", shading: bool = True,
           elevation_deg: float = 35.0, azimuth_deg: float = 30.0) -> RenderedImage:
    """Ray-cast ``obj`` (a Result or a result file) into an RGBA image (see the module docstring).

    Args:
        view: top | oblique | side | section.
        width, height: pixels (height default: the view's aspect).
        color_by: fiber | height | kind | diameter.
        box_um: (x0, y0, z0, x1, y1, z1) µm: the part of the scene shown (top: the x–y window; side:
            x and z; default the periodic tile and the full height).
        section_um: height of the ``section`` view (default half the headline thickness).
        shading: False gives flat colours (no light, no depth cue).
    Returns a :class:`RenderedImage` (H, W, 4) uint8; ``.info`` has ``n_primitives``, ``bvh_s``,
    ``cast_s``, ``wall_s``, ``device``, ``pixel_um``.
    """
    from .device import init_warp, resolve_device
    from .results import Result, load_result

    t0 = time.perf_counter()
    if view not in VIEWS:
        raise BadInputError(f'unknown view "{view}"; allowed: {", ".join(VIEWS)}', key="--view")
    if color_by not in COLOR_BY:
        raise BadInputError(f'unknown colouring "{color_by}"; allowed: {", ".join(COLOR_BY)}', key="--color-by")
    for name, v in (("--width", width), ("--height", height)):
        if v is not None and not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_PIXELS):
            raise BadInputError(f"{name} must be an integer from 1 to {MAX_PIXELS} (got {v!r})", key=name)
    box = _parse_box(box_um)
    if not isinstance(obj, Result):
        obj = load_result(obj)
    a, b, r, label, body, domain, kind = _primitives(obj)
    dev = resolve_device(device)
    wp = init_warp()
    # the scene's extent
    lo_all = np.minimum(a, b) - r[:, None]
    hi_all = np.maximum(a, b) + r[:, None]
    if domain is not None:
        lx, ly = domain
        x0, y0, x1, y1 = (box[0], box[1], box[3], box[4]) if box else (0.0, 0.0, lx, ly)
        z0 = box[2] if box else min(0.0, float(lo_all[:, 2].min()))
        z1 = box[5] if box else float(hi_all[:, 2].max())
    else:  # a jet: frame the path with some room around it (it is centimetres tall, millimetres wide)
        lo, hi = lo_all.min(0), hi_all.max(0)
        c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        half[:2] = np.maximum(half[:2], 0.35 * (hi[2] - lo[2]))
        lo, hi = c - half, c + half
        x0, y0, z0 = (box[0], box[1], box[2]) if box else tuple(lo)
        x1, y1, z1 = (box[3], box[4], box[5]) if box else tuple(hi)
    # the primitives of the view: periodic images fill a window; the oblique view shows each solid once
    if domain is not None:
        from .export.solids import Solids

        sol = Solids(a, b, r, label, domain, {}, body)
        if view == "oblique":
            mid = 0.5 * (a + b)
            sx = np.floor((mid[:, 0] - x0) / domain[0]) * domain[0]
            sy = np.floor((mid[:, 1] - y0) / domain[1]) * domain[1]
            shift = np.stack([-sx, -sy, np.zeros_like(sx)], 1)
            a, b = a + shift, b + shift
        else:
            img = sol.periodic_images((x0, y0), (x1, y1), 0.0)
            a, b, r, label, body = img.a, img.b, img.r, img.label, img.body
    if box is not None:  # keep what reaches into the box
        lo_p, hi_p = np.minimum(a, b) - r[:, None], np.maximum(a, b) + r[:, None]
        keep = np.all((hi_p >= np.array(box[:3])) & (lo_p <= np.array(box[3:])), axis=1)
        a, b, r, label, body = a[keep], b[keep], r[keep], label[keep], body[keep]
    if not len(r):
        raise BadInputError("nothing to render in this box", key="--box-um")
    um = 1e6
    A, B, R = (a * um).astype(np.float32), (b * um).astype(np.float32), (r * um).astype(np.float32)
    t1 = time.perf_counter()
    wa = wp.array(A, dtype=wp.vec3, device=dev)
    wb = wp.array(B, dtype=wp.vec3, device=dev)
    wr = wp.array(R, dtype=float, device=dev)
    lowers = wp.array(np.minimum(A, B) - R[:, None], dtype=wp.vec3, device=dev)
    uppers = wp.array(np.maximum(A, B) + R[:, None], dtype=wp.vec3, device=dev)
    bvh = wp.Bvh(lowers, uppers)
    wp.synchronize_device(dev)
    bvh_s = time.perf_counter() - t1
    X0, Y0, Z0, X1, Y1, Z1 = (v * um for v in (x0, y0, z0, x1, y1, z1))
    if view == "top" or view == "section":
        W = width
        H = height or max(1, round(W * (Y1 - Y0) / (X1 - X0)))
        px = (X1 - X0) / W
        xs = X0 + (np.arange(W) + 0.5) * (X1 - X0) / W
        ys = Y1 - (np.arange(H) + 0.5) * (Y1 - Y0) / H  # row 0 at the top of the picture: +y up
        gx, gy = np.meshgrid(xs, ys)
        if view == "section":
            zc = (section_um if section_um is not None else 0.5 * float(obj.summary.get("thickness_um") or Z1))
            if not (math.isfinite(zc) and Z0 <= zc <= Z1):
                raise BadInputError(f"the section height must be within the scene, {Z0:.4g} to {Z1:.4g} µm "
                                    f"(got {zc})", key="--section-um")
        origin = np.stack([gx, gy, np.full_like(gx, Z1 + 1.0)], -1).reshape(-1, 3)
        direction = np.tile(np.array([0.0, 0.0, -1.0]), (W * H, 1))
    elif view == "side":
        W = width
        H = height or max(1, round(W * (Z1 - Z0) / (X1 - X0)))
        px = (X1 - X0) / W
        xs = X0 + (np.arange(W) + 0.5) * (X1 - X0) / W
        zs = Z1 - (np.arange(H) + 0.5) * (Z1 - Z0) / H
        gx, gz = np.meshgrid(xs, zs)
        y_eye = float(np.minimum(A, B)[:, 1].min() - R.max() - 1.0)  # in front of every solid
        origin = np.stack([gx, np.full_like(gx, y_eye), gz], -1).reshape(-1, 3)
        direction = np.tile(np.array([0.0, 1.0, 0.0]), (W * H, 1))
    else:  # oblique: a perspective camera looking at the tile's centre
        W = width
        H = height or max(1, round(W * 0.75))
        c = np.array([(X0 + X1) / 2, (Y0 + Y1) / 2, (Z0 + Z1) / 2])
        el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
        fwd = -np.array([math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el)])
        span = max(X1 - X0, Y1 - Y0, Z1 - Z0)
        fov = math.radians(30.0)
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        # the nearest distance at which all eight corners of the box are in the picture (5 % margin)
        corners = np.array([[x, y, z] for x in (X0, X1) for y in (Y0, Y1) for z in (Z0, Z1)]) - c
        tx, ty = math.tan(fov / 2), math.tan(fov / 2) * H / W
        dist = float(np.max(np.maximum(np.abs(corners @ right) / tx, np.abs(corners @ up) / ty) - corners @ fwd))
        eye = c - fwd * dist * 1.05
        sx = (np.arange(W) + 0.5) / W * 2 - 1
        sy = 1 - (np.arange(H) + 0.5) / H * 2
        gx, gy = np.meshgrid(sx * math.tan(fov / 2), sy * math.tan(fov / 2) * H / W)
        d = fwd[None, None] + gx[..., None] * right + gy[..., None] * up
        direction = (d / np.linalg.norm(d, axis=-1, keepdims=True)).reshape(-1, 3)
        origin = np.tile(eye, (W * H, 1))
        px = span / W
    n = W * H
    t2 = time.perf_counter()
    if view == "section":
        pts = origin.copy()
        pts[:, 2] = zc
        hit_w = wp.zeros(n, dtype=int, device=dev)
        from .kernels.render import section_hits

        wp.launch(section_hits, dim=n, inputs=[bvh.id, wa, wb, wr, wp.array(pts.astype(np.float32), dtype=wp.vec3,
                                                                           device=dev), hit_w], device=dev)
        hit = hit_w.numpy()
        t = np.where(hit >= 0, 1.0, -1.0)
        normal = np.tile([0.0, 0.0, 1.0], (n, 1))
        hit_z = np.full(n, zc)
    else:
        from .kernels.render import cast_rays

        t_w = wp.zeros(n, dtype=float, device=dev)
        hit_w = wp.zeros(n, dtype=int, device=dev)
        nrm_w = wp.zeros(n, dtype=wp.vec3, device=dev)
        t_max = float(np.linalg.norm(np.array([X1 - X0, Y1 - Y0, Z1 - Z0])) * 4 + 1e6)
        wp.launch(cast_rays, dim=n, inputs=[bvh.id, wa, wb, wr, wp.array(origin.astype(np.float32), dtype=wp.vec3,
                                                                         device=dev),
                                            wp.array(direction.astype(np.float32), dtype=wp.vec3, device=dev),
                                            t_max, t_w, hit_w, nrm_w], device=dev)
        t, hit, normal = t_w.numpy(), hit_w.numpy(), nrm_w.numpy()
        hit_z = origin[:, 2] + t * direction[:, 2]
    cast_s = time.perf_counter() - t2
    rgba = _shade(hit, t, normal, hit_z, direction, label, body, R, color_by, shading, view, Z0, Z1)
    out = rgba.reshape(H, W, 4).view(RenderedImage)
    out.body_ids = np.where(hit >= 0, body[np.maximum(hit, 0)], -1).reshape(H, W)
    out.info = {"view": view, "width": W, "height": H, "pixel_um": px, "n_primitives": int(len(R)),
                "bvh_s": bvh_s, "cast_s": cast_s, "wall_s": time.perf_counter() - t0, "device": dev,
                "color_by": color_by, "box_um": [X0, Y0, Z0, X1, Y1, Z1]}
    return out


def _shade(hit, t, normal, hit_z, direction, label, body, R, color_by, shading, view, z0, z1) -> np.ndarray:
    n = len(hit)
    rgba = np.zeros((n, 4), np.uint8)
    m = hit >= 0
    if not m.any():
        return rgba
    h = hit[m]
    if color_by == "fiber":
        bh = body[h]  # body ids index the result's bodies: a table of a colour per body, not one per pixel
        base = _body_colours(np.arange(int(bh.max()) + 1))[bh] if bh.min() >= 0 else _body_colours(bh)
    elif color_by == "kind":
        base = np.array([KIND_RGB.get(int(k), (0.7, 0.7, 0.7)) for k in range(6)])[label[h].astype(int)]
    elif color_by == "height":
        base = _colormap((hit_z[m] - z0) / max(z1 - z0, 1e-12))
    else:
        rr = R[h].astype(np.float64)
        lo, hi = float(R.min()), float(R.max())
        base = _colormap((rr - lo) / (hi - lo)) if hi > lo else _colormap(np.full(len(rr), 0.5))
    if shading and view != "section":
        light = np.array([-0.45, 0.35, 0.82])
        light /= np.linalg.norm(light)
        nrm = normal[m]
        lam = np.clip(nrm @ light, 0.0, 1.0)
        f = 0.28 + 0.72 * lam
        if view in ("top", "side"):  # depth cue: the deepest visible layer at 55 % brightness
            depth = (hit_z[m] - z0) / max(z1 - z0, 1e-12) if view == "top" else 1.0 - t[m] / max(t[m].max(), 1e-12)
            f = f * (0.55 + 0.45 * np.clip(depth, 0.0, 1.0))
        else:
            tt = t[m]
            f = f * (1.0 - 0.45 * (tt - tt.min()) / max(np.ptp(tt), 1e-12))
        base = base * f[:, None]
    rgba[m, :3] = np.clip(np.round(base * 255), 0, 255).astype(np.uint8)
    rgba[m, 3] = 255
    return rgba
