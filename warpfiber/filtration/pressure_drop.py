"""Pressure drop of a fibrous medium, ΔP = μ U t / k (Eq. 4.7), for several permeability models.

All in SI. ``Kn = 2λ/d_f`` is the fibre Knudsen number; the slip models reduce to their no-slip
forms at Kn = 0.
- ``kuwabara`` (dissertation Eq. 4.6): k = d_f² Ku / (16 α).
- ``davies`` (Davies 1952, empirical): ΔP = 64 μ U t α^1.5 (1 + 56 α³) / d_f².
- ``pich`` (Pich 1966, slip flow on the Kuwabara cell):
  ΔP = 16 μ U t α (1 + 1.996 Kn) / (d_f² (Ku + 1.996 Kn (−½ ln α − ¼ + α²/4))).
- ``ksf`` (Kirsch, Stechkina & Fuchs, slip flow): drag per fibre length
  F = 4π μ U / (−½ ln α − 0.52 + 0.64 α + 1.43 (1 − α) Kn), fibre length per volume 4α/(π d_f²),
  so ΔP = 16 μ U t α / (d_f² (−½ ln α − 0.52 + 0.64 α + 1.43 (1 − α) Kn)).
"""

from __future__ import annotations

import math

from .single_fiber import kuwabara

PRESSURE_DROP_MODELS = ("kuwabara", "davies", "pich", "ksf")


def pressure_drop(model: str, media, velocity: float, air) -> float:
    """ΔP (Pa) of ``media`` at face velocity ``velocity`` (m/s) with the named model."""
    a, df, t, mu = media.svf, media.fiber_diameter, media.thickness, air.viscosity_Pa_s
    kn = 2.0 * air.mean_free_path_m / df
    base = 16.0 * mu * velocity * t * a / df ** 2
    if model == "kuwabara":
        return base / kuwabara(a)
    if model == "davies":
        return 64.0 * mu * velocity * t * a ** 1.5 * (1.0 + 56.0 * a ** 3) / df ** 2
    if model == "pich":
        return base * (1.0 + 1.996 * kn) / (kuwabara(a) + 1.996 * kn * (-0.5 * math.log(a) - 0.25 + 0.25 * a * a))
    if model == "ksf":
        return base / (-0.5 * math.log(a) - 0.52 + 0.64 * a + 1.43 * (1.0 - a) * kn)
    raise ValueError(model)
