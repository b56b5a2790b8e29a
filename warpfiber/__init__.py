"""warpfiber: physics-based virtual electrospun fibre mats, spacer media and dust cakes.

Public API (see ``shared/CONTRACT.md``)::

    import warpfiber as wf
    scene = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [200, 200]})
    result = wf.run(scene, device="auto", progress=True)
    result.summary; result.save("out.h5"); wf.load_result("out.h5")
    wf.export(result, "mat.stl")                     # or .obj .ply .vti .raw .xdmf .tiff
    table = wf.sweep("ps-mat", {"fibers.diameter_um": [2, 3, 4]}, "sweep-dir", seeds=3)
    wf.analyze("out.h5")                             # pore sizes, bubble point, orientation tensor
    wf.flow("out.h5")                                # permeability and pressure drop on the structure
    result.render(view="oblique").save("mat.png")    # a picture (shows itself in a notebook)
"""

import os as _os

from ._version import __version__

# In a source checkout the top-level ``kernels/`` and ``scenes/`` folders are the subpackages
# ``warpfiber.kernels`` and ``warpfiber.scenes`` (an installed wheel maps them with setuptools
# ``package-dir``). Letting the package path include the checkout root makes
# ``PYTHONPATH=$PWD python -c "import warpfiber"`` work without ``pip install``.
_here = _os.path.dirname(_os.path.abspath(__file__))
_root = _os.path.dirname(_here)
if not _os.path.isdir(_os.path.join(_here, "kernels")) and _os.path.isfile(
    _os.path.join(_root, "kernels", "__init__.py")
):
    __path__.append(_root)  # noqa: F821  (package __path__)

from . import device as _device  # noqa: E402,F401  (quiets Warp before any kernel import)
from .errors import BadInputError, SimulationError, WarpfiberError  # noqa: E402
from .scene import Scene, load_scene, bundled_scenes  # noqa: E402
from .results import Result, load_result  # noqa: E402
from .runner import run  # noqa: E402
from .filtration import Media, filtration  # noqa: E402
from .export import export  # noqa: E402
from .sweep import sweep  # noqa: E402  (Dask is imported only when a sweep runs)
from .analysis.analyze import analyze  # noqa: E402  (scipy is imported only when an analysis runs)
from .flow import flow  # noqa: E402
from .render import render  # noqa: E402

__all__ = [
    "__version__",
    "BadInputError",
    "SimulationError",
    "WarpfiberError",
    "Scene",
    "load_scene",
    "bundled_scenes",
    "Result",
    "load_result",
    "run",
    "Media",
    "filtration",
    "export",
    "sweep",
    "analyze",
    "flow",
    "render",
]
