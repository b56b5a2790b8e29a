"""Dust cakes: rigid bodies of equal spheres (spherocylinders, bricks, dandelions) falling under a
body force onto a periodic collector and frozen at first contact (dissertation ch. 5).

Two engines: :class:`BallisticDust` (:mod:`.ballistic`: the exact first contact, no time stepping;
the default) and :class:`~.dynamic.DynamicDust` (every sphere time-stepped with bonds and the
non-penetration correction: the dissertation's reference). The kind registers itself here.
"""

from __future__ import annotations

import time

from ..checkpoint import run_engine
from ..kinds import SceneKind, register
from ..memory import BYTES_PER_SPHERE, GRID_TABLE, heightmap_bytes
from ..results import Result
from .ballistic import BallisticDust, DustConfig, dust_result, bulk_svf, spheres_by_body
from .dynamic import DynamicDust

__all__ = ["BallisticDust", "DynamicDust", "DustConfig", "bulk_svf", "spheres_by_body", "run_dust", "estimate_bytes"]


def run_dust(scene, device: str, progress: bool = False, checkpointer=None, restore=None) -> Result:
    """Deposit a dust cake. ``restore``/``checkpointer``: see warpfiber.checkpoint (ballistic: at body
    boundaries; dynamic: at frame boundaries, bodies in flight included)."""
    cfg = DustConfig.from_scene(scene)
    solver = scene["solver"]  # validated: every key present, the schema's defaults filled in
    search = solver["contact_search"]
    t0 = time.perf_counter()
    extra = {}
    if cfg.mode == "dynamic":
        # on the CPU all slots run on one thread, so concurrency only adds empty slots to each step
        flight = solver["bodies_in_flight"] or (1 if device == "cpu" else 1024)
        dyn = DynamicDust(cfg, device, search, in_flight=flight,
                          check_every=solver["check_every"], dt_safety=solver["dt_safety"], dt_fixed=solver["dt_s"])
        run_engine(dyn, progress, checkpointer, restore)
        t0 -= dyn.elapsed_s
        eng = dyn.frozen
        extra = {"steps": dyn.steps, "integrator": "RK4 + non-penetration correction", "dt_min_s": dyn.dt_min,
                 "dt_max_s": dyn.dt_max, "bodies_in_flight": dyn.slots,
                 "spring_N_m_kg": cfg.spring, "damping_N_s_m_kg": cfg.damping}
    else:
        eng = BallisticDust(cfg, device, search)
        run_engine(eng, progress, checkpointer, restore)
        extra = {"integrator": "exact first contact (no time step)"}
        t0 -= eng.elapsed_s
    res = dust_result(scene, cfg, eng, time.perf_counter() - t0)
    res.summary.update(extra)
    return res



def estimate_bytes(scene) -> tuple[int, int]:
    """(device bytes, host bytes) a dust run of ``scene`` needs (:mod:`warpfiber.memory`)."""
    cfg = DustConfig.from_scene(scene)
    spheres = cfg.n_bodies * len(cfg.template)
    hmap = heightmap_bytes(cfg.lx, cfg.ly, cfg.diameter)
    dev = spheres * BYTES_PER_SPHERE + 2 * GRID_TABLE + hmap
    return dev, 2 * dev


KIND = register(SceneKind("dust", run_dust, estimate_bytes, checkpoints=True))
