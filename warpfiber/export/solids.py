"""The solids of a result as capsules (fibre segments) and spheres, with their exact volume.

A fibre is the chain of capsules between consecutive beads (radius = bead radius): a smooth tube
with hemispherical ends. Spacers and dust spheres are capsules of zero length. Everything in
metres; labels say which body type a primitive belongs to (for ``split`` exports).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BadInputError

#: body-type labels (voxel values of a ``split`` volume; solid names of a ``split`` mesh)
LABELS = {1: "fibers", 2: "spacers", 3: "particles", 4: "substrate"}


@dataclass(frozen=True)
class Solids:
    """Capsules a–b with radius r (m), shape (P, 3), (P, 3), (P,); ``label`` (P,) int8 (see
    :data:`LABELS`); ``domain`` (Lx, Ly) in m (periodic in x and y); ``volume`` {label: exact solid
    volume in m³} (see :func:`from_result`)."""

    a: np.ndarray
    b: np.ndarray
    r: np.ndarray
    label: np.ndarray
    domain: tuple[float, float]
    volume: dict
    body: np.ndarray | None = None  # (P,) the body (fibre, spacer, dust body) each primitive belongs to

    @property
    def top(self) -> float:
        """Highest point of any solid (m)."""
        return float(np.max(np.maximum(self.a[:, 2], self.b[:, 2]) + self.r)) if len(self.r) else 0.0

    @property
    def min_diameter(self) -> float:
        return float(2 * self.r.min()) if len(self.r) else 0.0

    def labels_present(self) -> list[int]:
        return [int(v) for v in np.unique(self.label)]

    def periodic_images(self, lo, hi, margin: float) -> "Solids":
        """Copies shifted by whole periods (Lx, Ly) so that every capsule reaching into the in-plane
        box [lo, hi] (m, with ``margin``) appears there once per image; chains are stored unwrapped
        (a fibre may run several periods), so the shifts are found per capsule."""
        lx, ly = self.domain
        cols = []
        for axis, period in ((0, lx), (1, ly)):
            pmin = np.minimum(self.a[:, axis], self.b[:, axis]) - self.r - margin
            pmax = np.maximum(self.a[:, axis], self.b[:, axis]) + self.r + margin
            k_lo = np.ceil((lo[axis] - pmax) / period).astype(np.int64)
            k_hi = np.floor((hi[axis] - pmin) / period).astype(np.int64)
            cols.append((k_lo, np.maximum(k_hi - k_lo + 1, 0)))
        (kx0, nxs), (ky0, nys) = cols
        count = nxs * nys
        src = np.repeat(np.arange(len(self.r)), count)
        # position of each copy within its capsule's (nx × ny) block of shifts
        first = np.repeat(np.cumsum(count) - count, count)
        local = np.arange(len(src)) - first
        kx = kx0[src] + local // np.maximum(nys[src], 1)
        ky = ky0[src] + local % np.maximum(nys[src], 1)
        shift = np.stack([kx * lx, ky * ly, np.zeros(len(src))], axis=1)
        return Solids(self.a[src] + shift, self.b[src] + shift, self.r[src], self.label[src],
                      self.domain, self.volume, None if self.body is None else self.body[src])


def from_result(result) -> Solids:
    """Capsules and spheres of a mat or dust result (HDF5 contract layout).

    Exact volumes: a fibre is π r² L + 4/3 π r³ (tube of its centreline length L with two
    hemispherical ends; where the chain bends, consecutive capsules overlap by O(r³θ²), negligible
    for the gentle bends of a deposit); a spacer 4/3 π r³; a dust body the union of its spheres
    (the summary's ``body_volume_um3``, inclusion–exclusion, ``warpfiber.dust.bodies``). Solids of
    different bodies do not overlap (``max_overlap_frac`` ≤ 0.01), so these add.
    """
    arr = result.arrays
    kind = result.summary.get("kind")
    need = ("beads/position_m", "beads/radius_m", "beads/body", "bodies/kind", "domain/size_m")
    missing = [k for k in need if k not in arr]
    if kind not in ("mat", "dust", "process") or missing:
        raise BadInputError(f"nothing to export: a {kind!r} result without "
                            f"{', '.join(missing) or 'a deposit'} (export needs a mat or dust result)",
                            file=str(result.path or "result"))
    x = np.asarray(arr["beads/position_m"], dtype=np.float64)
    r = np.asarray(arr["beads/radius_m"], dtype=np.float64)
    body = np.asarray(arr["beads/body"])
    kinds = np.asarray(arr["bodies/kind"])
    kinds = np.array([k.decode() if isinstance(k, bytes) else str(k) for k in kinds])
    lx, ly = (float(v) for v in arr["domain/size_m"])
    bead_kind = kinds[body] if len(body) else np.array([], dtype=str)
    is_fiber = bead_kind == "fiber"
    a_list, b_list, r_list, lab, bod = [], [], [], [], []
    volume = {}
    if is_fiber.any():
        off = np.asarray(arr["fibers/offsets"], dtype=np.int64)
        idx = np.arange(off[-1])
        last = np.zeros(off[-1], dtype=bool)
        last[off[1:] - 1] = True
        i0 = idx[~last]
        a_list.append(x[i0]); b_list.append(x[i0 + 1]); r_list.append(r[i0])
        lab.append(np.full(len(i0), 1, np.int8)); bod.append(body[i0])
        seg_len = np.linalg.norm(x[i0 + 1] - x[i0], axis=1)
        fid = np.searchsorted(off, i0, side="right") - 1
        length = np.bincount(fid, weights=seg_len, minlength=len(off) - 1)
        rf = r[off[:-1]]
        volume[1] = float(np.sum(np.pi * rf**2 * length + 4.0 / 3.0 * np.pi * rf**3))
    sp = bead_kind == "spacer"
    if sp.any():
        a_list.append(x[sp]); b_list.append(x[sp]); r_list.append(r[sp])
        lab.append(np.full(int(sp.sum()), 2, np.int8)); bod.append(body[sp])
        volume[2] = float(np.sum(4.0 / 3.0 * np.pi * r[sp] ** 3))
    dust = ~is_fiber & ~sp
    if dust.any():
        a_list.append(x[dust]); b_list.append(x[dust]); r_list.append(r[dust])
        lab.append(np.full(int(dust.sum()), 3, np.int8)); bod.append(body[dust])
        bv = result.summary.get("body_volume_um3")
        n_bodies = len(np.unique(body[dust]))
        volume[3] = float(bv) * 1e-18 * n_bodies if bv else float(np.sum(4.0 / 3.0 * np.pi * r[dust] ** 3))
    if not a_list:
        raise BadInputError("the result holds no solids to export", file=str(result.path or "result"))
    return Solids(np.concatenate(a_list), np.concatenate(b_list), np.concatenate(r_list),
                  np.concatenate(lab), (lx, ly), volume, np.concatenate(bod).astype(np.int64))
