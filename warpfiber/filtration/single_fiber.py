"""Single-fibre collection efficiencies and aerosol properties (numpy, SI; dissertation Eqs. 4.2–4.5).

Each function is one published correlation; ``α`` is the fibres' solid volume fraction.
"""

from __future__ import annotations

import math

import numpy as np

K_BOLTZMANN = 1.380649e-23  # J/K


def kuwabara(alpha):
    """Kuwabara hydrodynamic factor Ku = −ln α / 2 − 3/4 + α − α²/4 (cell model)."""
    return -0.5 * np.log(alpha) - 0.75 + alpha - 0.25 * alpha ** 2


def cunningham(dp, mean_free_path):
    """Cunningham slip correction C_c = 1 + Kn (1.257 + 0.4 exp(−1.1/Kn)), Kn = 2λ/d_p (Davies 1945)."""
    kn = 2.0 * mean_free_path / np.asarray(dp, dtype=float)
    return 1.0 + kn * (1.257 + 0.4 * np.exp(-1.1 / kn))


def diffusion_coefficient(dp, cc, temperature, viscosity):
    """Stokes–Einstein particle diffusivity D = k_B T C_c / (3π μ d_p) (m²/s)."""
    return K_BOLTZMANN * temperature * cc / (3.0 * math.pi * viscosity * np.asarray(dp, dtype=float))


def diffusion_stechkina(pe, ku):
    """Eq. 4.3 (Stechkina): E_D = 2.9 Ku^(−1/3) Pe^(−2/3) + 0.62 / Pe, Pe = U d_f / D.
    Exceeds 1 for Pe ≲ 10 (the caller guards it)."""
    pe = np.asarray(pe, dtype=float)
    return 2.9 * ku ** (-1.0 / 3.0) * pe ** (-2.0 / 3.0) + 0.62 / pe


def interception_lee_liu(r, alpha, ku):
    """Eq. 4.4 (Lee & Liu): E_R = 0.6 (1 − α)/Ku · R²/(1 + R), R = d_p/d_f."""
    r = np.asarray(r, dtype=float)
    return 0.6 * (1.0 - alpha) / ku * r ** 2 / (1.0 + r)


def impaction_landahl_herrmann(stk):
    """Eq. 4.5 (Landahl & Herrmann): E_I = Stk³ / (Stk³ + 0.77 Stk² + 0.22), Stk on the fibre diameter."""
    stk = np.asarray(stk, dtype=float)
    return stk ** 3 / (stk ** 3 + 0.77 * stk ** 2 + 0.22)
