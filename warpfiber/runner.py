"""``wf.run``: dispatch a validated scene to its capability and time it."""

from __future__ import annotations

import time

from ._version import __version__
from .device import device_name, resolve_device
from .errors import NotAvailableError
from .results import Result
from .scene import Scene, load_scene


def run(scene: Scene | str, device: str = "auto", progress: bool = False) -> Result:
    """Run a scene (a :class:`Scene`, a path or a bundled name) and return its :class:`Result`.

    The summary always holds ``kind``, ``scene``, ``seed``, ``device``, ``warpfiber_version``,
    ``wall_s`` and ``steps`` besides the capability's own keys.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    dev = resolve_device(device)
    t0 = time.perf_counter()
    if scene.kind == "mat":
        from .mat import run_mat

        result = run_mat(scene, dev, progress=progress)
    elif scene.kind == "dust":
        from .dust import run_dust

        result = run_dust(scene, dev, progress=progress)
    else:
        issue = {"jet": 7, "process": 7}[scene.kind]
        raise NotAvailableError(f'scene kind "{scene.kind}" is not available yet (planned in issue {issue})')
    head = {
        "kind": scene.kind,
        "scene": scene.name,
        "seed": scene.seed,
        "device": device_name(dev),
        "warpfiber_version": __version__,
        "wall_s": round(time.perf_counter() - t0, 4),
    }
    result.summary = {**head, **result.summary}
    return result
