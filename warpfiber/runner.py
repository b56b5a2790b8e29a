"""``wf.run``: dispatch a validated scene to its capability and time it."""

from __future__ import annotations

import time
from pathlib import Path

from ._version import __version__
from .device import device_name, resolve_device
from .checkpoint import Checkpointer, load_checkpoint
from .kinds import kind_of
from .memory import check_fits
from .results import Result
from .scene import Scene, load_scene


def run(scene: Scene | str, device: str = "auto", progress: bool = False, checkpoint=None,
        resume: bool = False) -> Result:
    """Run a scene (a :class:`Scene`, a path or a bundled name) and return its :class:`Result`.

    The summary always holds ``kind``, ``scene``, ``seed``, ``device``, ``warpfiber_version``,
    ``wall_s`` and ``steps`` besides the capability's own keys.

    ``checkpoint``: a path; mats and dust write their state there every
    ``output.checkpoint_s`` seconds and when interrupted (:mod:`warpfiber.checkpoint`).
    ``resume``: continue from that checkpoint if it exists (same scene; else start over). The
    caller removes the checkpoint once the result is safely saved (``warpfiber run`` does).
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    dev = resolve_device(device)
    kind = kind_of(scene)
    check_fits(scene, dev)  # refuse up front, with the estimate, what would not fit
    t0 = time.perf_counter()
    ckpt, restore, resumed_from = None, None, None
    if checkpoint is not None and kind.checkpoints:
        ckpt = Checkpointer(checkpoint, scene, dev, scene["output"]["checkpoint_s"])
        if resume and Path(checkpoint).is_file():
            meta, arrays, resumed_from = load_checkpoint(checkpoint, scene)
            restore = (meta, arrays)
    kw = {"checkpointer": ckpt, "restore": restore} if kind.checkpoints else {}
    result = kind.run(scene, dev, progress=progress, **kw)
    head = {
        "kind": scene.kind,
        "scene": scene.name,
        "seed": scene.seed,
        "device": device_name(dev),
        "warpfiber_version": __version__,
        "wall_s": round(time.perf_counter() - t0, 4),
    }
    if restore is not None:
        head["resumed_from_checkpoint"] = True
        head["checkpoint_device"] = resumed_from
    result.summary = {**head, **result.summary}
    return result


def supports_checkpoints(scene: Scene) -> bool:
    """Whether runs of this scene's kind write checkpoints (mats and dust; jets are short and do not)."""
    return kind_of(scene).checkpoints
