"""Fibre-diameter distributions and the filtration of a polydisperse medium (issue 29).

A medium whose fibres have diameters d_k with fibre-length fractions f_k (Σ f_k = 1) and solid
fraction α holds a fibre length per volume L_v = 4α / (π Σ f_k d_k²). A fibre of diameter d_k
collects d_k E_k of the flux that meets it per unit length, so over a thickness t

    ln P = −t/(1 − α) Σ_k L_v f_k d_k E_k = −4 α t / (π (1 − α)) · Σ f_k d_k E_k / Σ f_k d_k²,

each E_k computed at its own diameter in the medium's flow (the same α). With d_eff² = Σ f_k d_k²
(the length-weighted RMS diameter) and E_eff = d_eff Σ f_k d_k E_k / Σ f_k d_k², this is Eq. 4.1 at
d_eff, and the drag per fibre length of a cell model that does not depend on d (Kuwabara, 4πμU/Ku)
gives ΔP at d_eff exactly (Davies' correlation is in d_f² too; the slip models' Kn at d_eff is an
approximation). One diameter: exactly the monodisperse formulas (a test).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import BadInputError


@dataclass(frozen=True)
class DiameterDistribution:
    """Fibre diameters (m) ``values`` with length fractions ``fractions`` (a discrete table), or a
    log-normal of length-weighted ``mean`` and ``sd`` (m) — how SEM diameter counts, taken per fibre
    crossing, sample a mat."""

    values: tuple = ()
    fractions: tuple = ()
    mean: float = 0.0
    sd: float = 0.0

    @classmethod
    def table(cls, values, fractions=None, by: str = "length") -> "DiameterDistribution":
        v = np.asarray(values, dtype=float).ravel()
        w = np.ones(len(v)) if fractions is None else np.asarray(fractions, dtype=float).ravel()
        if not len(v) or len(w) != len(v):
            raise BadInputError(f"give as many fractions as diameters ({len(v)} diameters, {len(w)} fractions)",
                                key="--fiber-length-fractions")
        if not (np.all(np.isfinite(v)) and np.all(v > 0) and np.all(v <= 1e-2)):
            raise BadInputError("fibre diameters must be > 0 and <= 10000 µm", key="--fiber-diameter-um")
        if not (np.all(np.isfinite(w)) and np.all(w >= 0) and w.sum() > 0):
            raise BadInputError("fractions must be finite, >= 0 and not all 0", key="--fiber-length-fractions")
        return cls(tuple(v.tolist()), tuple(length_fractions(v, w, by).tolist()))

    @classmethod
    def lognormal(cls, mean: float, sd: float) -> "DiameterDistribution":
        if not (math.isfinite(mean) and math.isfinite(sd) and 0 < mean <= 1e-2 and 0 <= sd <= 10 * mean):
            raise BadInputError(f"a log-normal needs 0 < mean <= 10000 µm and 0 <= sd <= 10 mean (got mean "
                                f"{mean * 1e6:g} µm, sd {sd * 1e6:g} µm)", key="--fiber-diameter-lognormal-um")
        return cls(mean=float(mean), sd=float(sd))

    @property
    def _mu_sigma(self):
        s2 = math.log1p((self.sd / self.mean) ** 2)
        return math.log(self.mean) - 0.5 * s2, math.sqrt(s2)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` diameters (m), each fibre length unit equally likely to carry any of them."""
        if self.values:
            return rng.choice(np.asarray(self.values), size=n, p=np.asarray(self.fractions))
        if self.sd == 0:  # exactly the mean (exp(log m) need not round back to m)
            return np.full(n, self.mean)
        mu, s = self._mu_sigma
        return rng.lognormal(mu, s, size=n)

    def discretize(self, k: int = 64) -> tuple[np.ndarray, np.ndarray]:
        """(diameters, length fractions): the table itself, or k equal-probability bins of the log-normal
        at their median quantiles (at k = 128 the RMS comes out 0.03 % low for sd/mean = 1/6, 0.16 % for
        1/3, 0.5 % for 1/2: the quadrature error of a polydisperse penetration)."""
        if self.values:
            return np.asarray(self.values), np.asarray(self.fractions)
        if self.sd == 0:
            return np.array([self.mean]), np.array([1.0])
        from statistics import NormalDist

        mu, s = self._mu_sigma
        q = (np.arange(k) + 0.5) / k
        z = np.array([NormalDist().inv_cdf(float(p)) for p in q])
        return np.exp(mu + s * z), np.full(k, 1.0 / k)

    @property
    def rms(self) -> float:
        """The length-weighted RMS diameter d_eff = sqrt(Σ f d²) (m), exact."""
        if self.values:
            return float(np.sqrt(np.dot(self.fractions, np.square(self.values))))
        mu, s = self._mu_sigma
        return math.exp(mu + s * s)  # E[d²]^½ of a log-normal: exp(μ + σ²)


def length_fractions(values, weights, by: str = "length") -> np.ndarray:
    """The fibre-length fractions (Σ = 1) of diameters ``values`` with ``weights`` that are fractions of
    "length" or of "mass" (mass ∝ length × d², so a length fraction ∝ mass fraction / d²); any unit of d."""
    v, w = np.asarray(values, dtype=float), np.asarray(weights, dtype=float)
    if by == "mass":
        w = w / v**2
    elif by != "length":
        raise BadInputError(f'fractions are "length" or "mass" fractions, got {by!r}', key="by")
    return w / w.sum()


def combine(efficiencies: list[dict], diameters: np.ndarray, fractions: np.ndarray, d_eff: float) -> dict:
    """The effective single-fibre efficiencies E_eff = d_eff Σ f_k d_k E_k / Σ f_k d_k² of per-diameter
    mechanism dicts (E_D, E_R, E_I, E_sum arrays over particles), so Eq. 4.1 at d_eff gives ln P."""
    den = float(np.dot(fractions, diameters**2))
    out = {}
    for key in ("E_D", "E_R", "E_I", "E_sum"):
        out[key] = d_eff * sum(f * d * e[key] for f, d, e in zip(fractions, diameters, efficiencies)) / den
    for key in ("Pe", "Stk", "Cc"):  # of the effective diameter's fibre, for the record
        out[key] = efficiencies[int(np.argmin(np.abs(diameters - d_eff)))][key]
    return out
