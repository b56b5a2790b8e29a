"""Checkpoints of long runs: ``warpfiber run --resume`` continues an interrupted run.

An engine that supports checkpoints (the fibre mat, dust in both modes) provides ``snapshot()`` ->
(meta, arrays) and ``restore(meta, arrays)``. A snapshot is taken at a body boundary (between two
fibres or two dust bodies; for time-stepped dust between two frames, bodies in flight included) with the random generator's state as it was at that boundary, so the
resumed run draws the same bodies and, on the same device, ends bit for bit where the
uninterrupted run would have (tested). :class:`Checkpointer` writes one atomically every
``output.checkpoint_s`` seconds of wall time, and once more when the run is interrupted (Ctrl-C:
the body in flight is lost, nothing before it). The file is ``<result>.ckpt`` (HDF5), removed when
the run finishes; it holds the scene text and is refused for any other scene.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ._version import __version__
from .errors import BadInputError
from .results import atomic_write_via

FORMAT = "warpfiber-checkpoint"


def checkpoint_path(result_path) -> Path:
    p = Path(result_path)
    return p.with_name(p.name + ".ckpt")


class Checkpointer:
    """Writes the engine's snapshots to ``path`` every ``every_s`` seconds (0: at every boundary)."""

    def __init__(self, path, scene, device: str, every_s: float):
        self.path, self.scene, self.device, self.every_s = Path(path), scene, device, float(every_s)
        self._last = time.monotonic()
        self.written = 0

    def tick(self, engine):
        """Called by the engine at each body boundary."""
        if time.monotonic() - self._last >= self.every_s:
            self.save(engine)

    def save(self, engine):
        meta, arrays = engine.snapshot()
        head = {"format": FORMAT, "warpfiber_version": __version__, "kind": self.scene.kind,
                "device": self.device, "scene": self.scene.to_toml()}

        def write(tmp):
            import h5py

            with h5py.File(tmp, "w") as f:
                for k, v in head.items():
                    f.attrs[k] = v
                f.attrs["meta"] = json.dumps(meta)
                for name, arr in arrays.items():
                    f.create_dataset(name, data=np.asarray(arr))

        atomic_write_via(self.path, write)
        self._last = time.monotonic()
        self.written += 1

    def remove(self):
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def load_checkpoint(path, scene) -> tuple[dict, dict, str]:
    """(meta, arrays, device it was written on) of a checkpoint for ``scene``; BadInputError if the
    file is not a checkpoint or belongs to another scene."""
    import h5py

    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise BadInputError("not a readable checkpoint (delete it to start over)", file=str(path)) from None
    try:
        with f:
            if f.attrs.get("format") != FORMAT:
                raise BadInputError("not a warpfiber checkpoint", file=str(path))
            if f.attrs["scene"] != scene.to_toml():
                raise BadInputError("the checkpoint is of a different scene (or other --set values); run without "
                                    "--resume to start over, or delete the checkpoint", file=str(path))
            meta = json.loads(f.attrs["meta"])
            arrays = {k: f[k][()] for k in f.keys()}
            device = str(f.attrs["device"])
    except (OSError, KeyError, ValueError, TypeError) as e:  # truncated or hand-edited
        raise BadInputError(f"a damaged checkpoint ({type(e).__name__}: {e}); run without --resume to start over",
                            file=str(path)) from None
    return meta, arrays, device


def rng_state(rng: np.random.Generator) -> dict:
    return rng.bit_generator.state


def set_rng_state(rng: np.random.Generator, state: dict):
    rng.bit_generator.state = state


def run_engine(engine, progress: bool, checkpointer: "Checkpointer | None", restore=None):
    """``engine.restore(*restore)`` if given, then ``engine.run(progress, checkpointer)``; on Ctrl-C
    the last boundary is saved before the interrupt goes on (the body or frame in flight is lost)."""
    if restore is not None:
        engine.restore(*restore)
    try:
        engine.run(progress, checkpointer)
    except KeyboardInterrupt:
        if checkpointer is not None and hasattr(engine, "_boundary"):
            checkpointer.save(engine)
        raise

