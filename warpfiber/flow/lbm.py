"""The D3Q19 TRT lattice Boltzmann solver (host side): a static model (the solid mask and the lattice
constants on the device), a state (two population buffers), and ``solve`` driving it to the steady
creeping flow. The kernels are ``kernels/lbm.py``; everything here is in lattice units.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..device import init_warp, load_kernels
from ..errors import SimulationError
from ..kernels.lbm import flux_z, moments
from ..kernels.lbm_d3q19 import stream_collide

#: D3Q19 velocities, each followed by its opposite
C = np.array([(0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1),
              (1, 1, 0), (-1, -1, 0), (1, -1, 0), (-1, 1, 0), (1, 0, 1), (-1, 0, -1), (1, 0, -1), (-1, 0, 1),
              (0, 1, 1), (0, -1, -1), (0, 1, -1), (0, -1, 1)], dtype=np.int32)
W = np.array([1 / 3] + [1 / 18] * 6 + [1 / 36] * 12)
OPP = np.array([0] + [i + 1 if i % 2 == 1 else i - 1 for i in range(1, 19)], dtype=np.int32)
#: bytes per node: two float32 population buffers, the solid byte
BYTES_PER_NODE = 2 * 19 * 4 + 1
#: relative change of U between checks below which the float32 populations have stopped moving
FLOAT32_FLOOR = 5e-7
#: Ginzburg's magic parameter: bounce-back walls exactly halfway, permeability independent of ν
MAGIC = 3.0 / 16.0


@dataclass(frozen=True)
class Relaxation:
    """TRT rates from τ⁺ (ν = (τ⁺ − ½)/3) and Λ = (τ⁺ − ½)(τ⁻ − ½)."""

    tau_plus: float = 1.0
    magic: float = MAGIC

    @property
    def nu(self) -> float:
        return (self.tau_plus - 0.5) / 3.0

    @property
    def omega_plus(self) -> float:
        return 1.0 / self.tau_plus

    @property
    def omega_minus(self) -> float:
        return 1.0 / (0.5 + self.magic / (self.tau_plus - 0.5))


class LBM:
    """A periodic box of nodes (nz, ny, nx), ``solid`` bool, on ``device``; body force along z."""

    def __init__(self, solid: np.ndarray, device: str, relax: Relaxation = Relaxation()):
        wp = init_warp()
        self.wp, self.device, self.relax = wp, device, relax
        self.shape = tuple(int(v) for v in solid.shape)
        nz, ny, nx = self.shape
        self.n = nx * ny * nz
        self.n_fluid = int(np.count_nonzero(~solid))
        self.solid = wp.array(np.ascontiguousarray(solid, dtype=np.uint8).ravel(), dtype=wp.uint8, device=device)
        self.cx, self.cy, self.cz = (wp.array(C[:, k].copy(), dtype=int, device=device) for k in range(3))
        # deviation from rest, f[i, node]: (19, n) arrays, as one flat array of 19 n would pass Warp's 2³¹
        # elements at 113 M nodes (a 1 mm² × 100 µm mat at 0.75 µm has 236 M)
        self.f = [wp.zeros((19, self.n), dtype=float, device=device) for _ in range(2)]
        self._sum = wp.zeros(1, dtype=wp.float64, device=device)
        self.steps = 0
        load_kernels(device, stream_collide, flux_z)

    def step(self, g: float, n: int = 1):
        """``n`` steps with body force ``g`` (lattice units) along z."""
        wp = self.wp
        nz, ny, nx = self.shape
        gv = wp.vec3(0.0, 0.0, float(g))
        r = self.relax
        for _ in range(n):
            wp.launch(stream_collide, dim=self.n, device=self.device,
                      inputs=[self.f[0], self.f[1], self.solid, nx, ny, nz, r.omega_plus, r.omega_minus, gv])
            self.f.reverse()
        self.steps += n

    def set_equilibrium(self, rho: np.ndarray, u: np.ndarray):
        """Start from the equilibrium of ρ' (nz, ny, nx) and u (nz, ny, nx, 3) (lattice units), one
        direction at a time (host memory of one direction's array, not nineteen)."""
        wp = self.wp
        rho = np.asarray(rho, np.float64).ravel()
        u = np.asarray(u, np.float64).reshape(-1, 3)
        solid = self.solid.numpy() != 0
        for i in range(19):
            fi = W[i] * (rho + 3.0 * (u @ C[i].astype(np.float64)))
            fi[solid] = 0.0
            src = wp.array(fi.astype(np.float32), dtype=float, device=self.device)
            self.f[0][i].assign(src)

    def superficial_velocity(self, g: float) -> float:
        """Mean u_z over all nodes (solid ones count 0): the Darcy velocity, for the residual."""
        wp = self.wp
        self._sum.zero_()
        wp.launch(flux_z, dim=self.n, device=self.device,
                  inputs=[self.f[0], self.solid, self.cz, float(g), self._sum])
        return float(self._sum.numpy()[0]) / self.n

    def fields(self, g: float) -> tuple[np.ndarray, np.ndarray]:
        """(ρ' (nz, ny, nx), u (nz, ny, nx, 3)) float32 of the steady state; 0 in solid."""
        wp = self.wp
        nz, ny, nx = self.shape
        rho = wp.zeros(self.n, dtype=float, device=self.device)
        u = wp.zeros(self.n, dtype=wp.vec3, device=self.device)
        wp.launch(moments, dim=self.n, device=self.device,
                  inputs=[self.f[0], self.solid, self.cx, self.cy, self.cz, wp.vec3(0.0, 0.0, float(g)),
                          rho, u])
        return rho.numpy().reshape(self.shape), u.numpy().reshape(self.shape + (3,))


def solve(lbm: LBM, g: float, tol: float = 1e-5, max_steps: int = 500_000, check_every: int | None = None,
          progress=None) -> dict:
    """Step ``lbm`` to steady state under body force ``g``.

    Converged when the estimated relative distance of the superficial velocity U from its steady value
    is below ``tol`` on two checks in a row. The estimate extrapolates the approach as geometric: with
    d_k = U_k − U_{k−1} between checks and q = d_k / d_{k−1} in (0, 1), the remaining change is
    |d_k| q / (1 − q) (Aitken); while the approach is not yet geometric, |d_k| × 100; once |d_k| is
    below float32's floor (:data:`FLOAT32_FLOOR` × U), |d_k| itself (so ``tol`` ≥ 1e-6 always ends).
    Returns ``steps``, ``residual``, ``U`` (the last superficial velocity), ``wall_s``."""
    nz, ny, nx = lbm.shape
    k = check_every or int(min(2000, max(50, round(0.02 * max(nz, ny, nx) ** 2))))
    t0 = time.perf_counter()
    hist = [0.0]
    residual, calm = math.inf, 0
    while lbm.steps < max_steps:
        lbm.step(g, min(k, max_steps - lbm.steps))
        U = lbm.superficial_velocity(g)
        if not math.isfinite(U):
            raise SimulationError(f"the flow solve diverged (non-finite velocity) after {lbm.steps} steps")
        d1 = U - hist[-1]
        d0 = hist[-1] - hist[-2] if len(hist) > 1 else 0.0
        hist.append(U)
        if U == 0.0:
            residual = math.inf if lbm.steps < 10 * k else 0.0
        elif abs(d1) <= FLOAT32_FLOOR * abs(U):  # no longer moving at float32's precision
            residual = abs(d1) / abs(U)
        else:
            q = d1 / d0 if d0 != 0.0 else 0.0
            rem = abs(d1) * q / (1.0 - q) if 0.0 < q < 0.99 else abs(d1) * 100.0
            residual = rem / abs(U)
        if progress is not None:
            progress.update(k, residual=f"{residual:.2e}")
        calm = calm + 1 if residual < tol else 0
        if calm >= 2 or (U == 0.0 and lbm.steps >= 10 * k):
            break
    return {"steps": lbm.steps, "residual": residual, "U": hist[-1], "wall_s": time.perf_counter() - t0,
            "converged": calm >= 2}
