"""Results: the summary, the validated scene and the arrays, saved as HDF5 (contract layout).

Layout: ``/summary`` (attributes = summary keys), ``/scene`` (attribute ``toml``), datasets such as
``/beads/position_m`` (N×3), ``/beads/radius_m`` (N), ``/beads/body`` (N), ``/bodies/kind``,
``/fibers/offsets`` (CSR into beads), ``/profile/z_um``, ``/profile/svf``. SI units, named in the
dataset name or a ``units`` attribute. Files are written to a temporary name in the target folder
and renamed, so a crash never leaves a truncated result under the requested name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import BadInputError
from .safety import check_input_file, check_output_path, temp_beside

FORMAT = "warpfiber-result"
FORMAT_VERSION = 1


def _plain(v):
    """numpy scalars -> Python scalars (for JSON and HDF5 attributes)."""
    if isinstance(v, np.generic):
        return v.item()
    return v


class Result:
    """A finished run.

    Attributes:
        summary: dict of the contract's summary keys (JSON-serializable).
        scene: the validated :class:`~warpfiber.Scene`.
        arrays: ``{"beads/position_m": ndarray, ...}`` HDF5 dataset path -> array (SI units).
        units: optional ``{dataset path: unit string}`` stored as the dataset's ``units`` attribute.
    """

    def __init__(self, summary: Mapping[str, Any], scene, arrays: Mapping[str, np.ndarray] | None = None,
                 units: Mapping[str, str] | None = None):
        self.summary = {k: _plain(v) for k, v in summary.items()}
        self.scene = scene
        self.arrays = dict(arrays or {})
        self.units = dict(units or {})
        self.path: Path | None = None  # the file it was loaded from, if any

    def __getitem__(self, path: str) -> np.ndarray:
        return self.arrays[path]

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically: a temporary file in the same folder, then ``os.replace``."""
        import h5py

        def write(tmp):
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = FORMAT
                f.attrs["format_version"] = FORMAT_VERSION
                s = f.create_group("summary")
                for k, v in self.summary.items():
                    s.attrs[k] = "" if v is None else v
                g = f.create_group("scene")
                g.attrs["toml"] = self.scene.to_toml()
                for name, arr in self.arrays.items():
                    ds = f.create_dataset(name, data=np.asarray(arr), compression="gzip"
                                          if np.asarray(arr).size > 4096 else None)
                    if name in self.units:
                        ds.attrs["units"] = self.units[name]

        return atomic_write_via(path, write)

    def render(self, **options):
        """A picture of this result: :func:`warpfiber.render.render` (an RGBA array that shows itself in a
        notebook), e.g. ``result.render(view="oblique", width=800)``."""
        from .render import render

        return render(self, **options)

    def summary_json(self) -> str:
        """The summary as one JSON object; a non-finite number (not valid JSON) is written as null."""
        def finite(v):
            if isinstance(v, float) and not np.isfinite(v):
                return None
            if isinstance(v, (list, tuple)):
                return [finite(x) for x in v]
            return v

        return json.dumps({k: finite(v) for k, v in self.summary.items()}, sort_keys=False, allow_nan=False,
                          default=str)


def atomic_write_via(path: str | os.PathLike, write) -> Path:
    """Call ``write(tmp_path)`` on a temporary file next to ``path``, then rename it to ``path``
    (``os.replace``): readers see the old file or the complete new one, never a partial one. The
    temporary is removed on every exit path that Python sees; one left by ``kill -9`` carries the
    writer's pid and is removed by the next run on ``path`` (:mod:`warpfiber.safety`). A folder or a
    special file at ``path`` is refused, never replaced."""
    path = check_output_path(path, probe=False)
    try:
        tmp = temp_beside(path)
    except OSError as e:
        raise BadInputError(f"cannot write in the folder {path.parent}: {e.strerror or e}", file=str(path)) from None
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write_via`)."""
    return atomic_write_via(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def load_result(path: str | os.PathLike, arrays: bool = True) -> Result:
    """Read a result file written by :meth:`Result.save`.

    Raises :class:`BadInputError` (exit 2) when the file is missing or not a warpfiber result.
    """
    import h5py

    from .scene import Scene

    path = check_input_file(path, "result file")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise BadInputError("not an HDF5 file (expected a warpfiber result written by `warpfiber run`)",
                            file=str(path)) from None
    try:
        with f:
            if f.attrs.get("format") != FORMAT or "summary" not in f or "scene" not in f:
                raise BadInputError("an HDF5 file, but not a warpfiber result (no /summary and /scene)",
                                    file=str(path))
            if "toml" not in f["scene"].attrs:
                raise BadInputError("a damaged warpfiber result: /scene has no toml attribute (the scene it was "
                                    "run with); rerun the scene to rebuild it", file=str(path))
            summary = {k: _plain(v) for k, v in f["summary"].attrs.items()}
            summary = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in summary.items()}
            toml = f["scene"].attrs["toml"]
            scene = Scene.from_toml(toml.decode() if isinstance(toml, bytes) else str(toml), source=f"{path}:/scene",
                                    stored=True)
            data, units = {}, {}
            if arrays:
                def visit(name, obj):
                    if isinstance(obj, h5py.Dataset):
                        data[name] = obj[()]
                        if "units" in obj.attrs:
                            units[name] = obj.attrs["units"]
                f.visititems(visit)
    except (OSError, KeyError, ValueError, TypeError, AttributeError) as e:  # truncated or hand-edited
        raise BadInputError(f"a damaged warpfiber result ({type(e).__name__}: {e}); rerun the scene to rebuild it",
                            file=str(path)) from None
    res = Result(summary, scene, data, units)
    res.path = path
    return res
