"""Polydisperse mats: each fibre draws its own diameter (issue 29).

A scene's ``[fibers.diameters]`` is a log-normal (mean ``fibers.diameter_um``, ``sd_um``) or a table
(``values_um`` with ``weights`` by length or mass), optionally bounded to [``min_um``, ``max_um``] (a draw
outside is drawn again: the distribution is truncated there). Every fibre of a mat is equally long, so a
length fraction is a fraction of fibres and a fibre draws by the length fractions.

The draws come from their own random stream (seeded by the scene's seed), so the fibres' positions and
angles are the same random numbers as in the monodisperse mat of the same seed. Fibres are drawn, in
order, until their mass is nearest the basis weight: ``n`` fibres where Σ_{i<n} m_i is closest to
basis_weight × area (m_i = ρ π d_i²/4 L), so the basis weight is honoured to within half a fibre.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import BadInputError
from ..filtration.polydisperse import DiameterDistribution

#: a stream of its own for the diameters: the fibres' placement stream is the monodisperse one
DIAMETER_STREAM = 0x29
#: fewest accepted draws per draw when truncating (below it the bounds hold almost none of the distribution)
MIN_ACCEPTANCE = 1e-3


def distribution_of(scene) -> DiameterDistribution | None:
    """The scene's fibre-diameter distribution (m), or None for a monodisperse mat."""
    dd = scene["fibers.diameters"] if "fibers.diameters" in scene else None
    if dd is None or dd["distribution"] == "monodisperse":
        return None
    if dd["distribution"] == "lognormal":
        return DiameterDistribution.lognormal(scene["fibers"]["diameter_um"] * 1e-6, dd["sd_um"] * 1e-6)
    w = dd["weights"] or None
    return DiameterDistribution.table([v * 1e-6 for v in dd["values_um"]], w, by=dd["weights_by"])


def bounds_of(scene) -> tuple[float, float]:
    """(lo, hi) m: the truncation of the drawn diameters (0, inf where unbounded)."""
    dd = scene["fibers.diameters"]
    return dd["min_um"] * 1e-6, (dd["max_um"] * 1e-6 or math.inf)


def draw(dist: DiameterDistribution, n: int, rng: np.random.Generator, lo: float, hi: float, source=None) -> np.ndarray:
    """``n`` diameters (m) of ``dist`` within [lo, hi], in draw order (rejection: a draw outside is drawn again)."""
    out = np.empty(0)
    tried = 0
    while len(out) < n:
        k = max(64, 2 * (n - len(out)))
        d = dist.sample(k, rng)
        tried += k
        out = np.concatenate([out, d[(d >= lo) & (d <= hi)]])
        if tried > 1e5 and len(out) < MIN_ACCEPTANCE * tried:
            raise BadInputError(f"[min_um, max_um] = [{lo * 1e6:g}, {hi * 1e6:g}] µm holds almost none of the diameter "
                                f"distribution ({len(out)} of {tried} draws)", file=source, key="fibers.diameters.min_um")
    return out[:n]


def draw_fibers(scene, target_mass: float, density: float, length_of, source=None) -> tuple[np.ndarray, float]:
    """(diameters (n,) m, fibre length m): the fibres of a polydisperse mat, drawn in order until their mass is
    nearest ``target_mass`` (kg). ``length_of(d_max)`` is the fibre length (m) a mat whose thickest fibre is
    ``d_max`` (m) allows (a straight fibre must clear its own periodic image by two diameters); the length
    and the count are found together, as the count sets which fibre is the thickest."""
    dist = distribution_of(scene)
    lo, hi = bounds_of(scene)
    rng = np.random.default_rng([scene.seed, DIAMETER_STREAM])
    pool = np.empty(0)
    d_max = 0.0  # from below: the length then only shrinks and the count only grows, pass after pass
    for _ in range(50):
        length = length_of(d_max)
        # enough draws that the pool's mass passes the target
        while True:
            mass = np.cumsum(density * math.pi / 4.0 * pool**2 * length)
            if len(pool) and mass[-1] >= target_mass:
                break
            need = max(16, int(1.5 * (target_mass - (mass[-1] if len(pool) else 0.0))
                               / (density * math.pi / 4.0 * dist.rms**2 * length)) + 1)
            pool = np.concatenate([pool, draw(dist, need, rng, lo, hi, source)])
        n = int(np.argmin(np.abs(mass - target_mass))) + 1
        if n > 1 and abs(mass[n - 2] - target_mass) <= abs(mass[n - 1] - target_mass):
            n -= 1
        new_max = float(pool[:n].max())
        if new_max == d_max:
            return pool[:n].copy(), length
        d_max = new_max
    raise AssertionError("the fibre count and length did not settle")  # d_max only grows, over finitely many draws


def describe(diameters: np.ndarray, lengths: np.ndarray | None = None) -> dict:
    """Summary keys of the drawn (or deposited) fibre diameters (m), weighted by fibre length (m; default equal):
    mean, standard deviation, RMS (the filtration's effective diameter), min, max, all µm."""
    d = np.asarray(diameters, float)
    w = np.ones(len(d)) if lengths is None else np.asarray(lengths, float)
    w = w / w.sum()
    mean = float(d[0]) if d.min() == d.max() else float(np.dot(w, d))  # all alike: exactly, not roundoff apart
    return {"fiber_diameter_um": mean * 1e6,
            "fiber_diameter_sd_um": float(np.sqrt(np.dot(w, (d - mean) ** 2))) * 1e6,  # 0 when all alike
            "fiber_diameter_rms_um": float(np.sqrt(np.dot(w, d * d))) * 1e6,
            "fiber_diameter_min_um": float(d.min()) * 1e6,
            "fiber_diameter_max_um": float(d.max()) * 1e6}
