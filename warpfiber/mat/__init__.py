"""Fibre mats: bead-spring fibres deposited one after another onto a periodic collector.

``run_mat(scene, device)`` builds the SI config (:mod:`.config`) and the :class:`MatEngine`
(:mod:`.engine`: the frozen deposit, the mobile chains and their solver), runs it, and assembles
the :class:`~warpfiber.results.Result` (:mod:`.result`). The kind registers itself here
(:mod:`warpfiber.kinds`).
"""

from __future__ import annotations


from ..checkpoint import run_engine
from ..errors import BadInputError
from ..kinds import SceneKind, register
from ..memory import BYTES_PER_BEAD, BYTES_PER_MOBILE_BEAD, GRID_TABLE, heightmap_bytes
from ..results import Result
from ..safety import warn
from .calibration import finite_size_warning, in_flight_warning
from .config import MatConfig
from .engine import MatEngine
from .result import mat_result

__all__ = ["MatConfig", "MatEngine", "mat_result", "run_mat", "estimate_bytes"]


def run_mat(scene, device: str, progress: bool = False, checkpointer=None, restore=None) -> Result:
    """Deposit a fibre mat for ``scene`` on ``device``; returns the :class:`Result`. ``restore``:
    (meta, arrays) of a checkpoint to continue from; ``checkpointer``: see warpfiber.checkpoint."""
    cfg = MatConfig.from_scene(scene)
    small = finite_size_warning(scene)
    if small:
        warn(small)
    crowded = in_flight_warning(scene, cfg.n_fibers)
    if crowded:
        warn(crowded)
    try:
        eng = MatEngine(cfg, device)
    except BadInputError as e:  # the engine's own checks know the key, the scene knows the file
        raise BadInputError(e.message, file=e.file or scene.source, key=e.key) from None
    run_engine(eng, progress, checkpointer, restore)
    res = mat_result(scene, cfg, eng, eng.engine_seconds())
    res.summary["finite_size_warning"] = small is not None
    res.summary["in_flight_warning"] = crowded is not None
    return res


def estimate_bytes(scene) -> tuple[int, int]:
    """(device bytes, host bytes) a mat run of ``scene`` needs (:mod:`warpfiber.memory`)."""
    cfg = MatConfig.from_scene(scene)
    beads = cfg.deposit_beads
    hmap = heightmap_bytes(cfg.lx, cfg.ly, cfg.d_min)  # cells of half the thinnest fibre
    mobile = min(cfg.fibers_in_flight, cfg.n_fibers) * (cfg.max_beads + 1) * BYTES_PER_MOBILE_BEAD
    dev = beads * BYTES_PER_BEAD + GRID_TABLE + hmap + cfg.n_spacers * 32 + mobile
    return dev, 2 * dev


KIND = register(SceneKind("mat", run_mat, estimate_bytes, checkpoints=True))
