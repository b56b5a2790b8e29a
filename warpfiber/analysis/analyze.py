"""``wf.analyze``: the numbers filter and nonwoven researchers report on a medium (issue 29).

Pore sizes and the bubble-point pore of the void (``pores``), the porosity and its profile from the
voxels, and — for a mat result — the fibre orientation tensor exact from the beads (``orientation``).
Input: a result (or its file), or a voxel image a user brings (TIFF stack, VTI, raw + JSON, HDF5/XDMF;
:mod:`warpfiber.voxels`).
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import BadInputError
from ..filtration import mat_diameter_keys

SAMPLES = ("thickness", "top")
#: default voxel: the thinnest solid's diameter / this (docs/analysis.md: the pore sizes move < 3 %
#: from d_f/4 to d_f/6 on ps-mat)
DEFAULT_PER_DIAMETER = 4.0


def analyze(obj, voxel_um: float | None = None, device: str = "cpu", periodic_z: bool = False,
            sample: str = "thickness", dr: float | None = None) -> dict:
    """Pore structure and fibre orientation of ``obj`` (a Result, a result file, a voxel image file or
    a :class:`~warpfiber.voxels.VoxelImage`).

    Args:
        voxel_um: voxel size (µm); default the thinnest solid's diameter / 4 for a result, the file's
            own voxel size for an image (required where the file has none).
        periodic_z: the image tiles along z too (a unit cell); no bubble point then.
        sample: for a result, the slab analysed: ``thickness`` (default: z from 0 to the summary's
            ``thickness_um``, the caliper thickness of a mat, the mean surface of a dust cake, so
            ``porosity`` matches the summary's) or ``top`` (up to the highest solid point).
        dr: pore-radius resolution in voxels (default max(0.25, r_max / 40)).

    Returns a dict (see docs/analysis.md): ``porosity``, ``pore_diameter_mean_um``,
    ``pore_diameter_median_um``, ``pore_diameter_d90_um``, ``pore_diameter_max_um``,
    ``bubble_point_diameter_um``, ``pore_size_distribution``, ``porosity_profile``, ``orientation_tensor``
    (3×3, rows x, y, z; mats only, else None) with ``in_plane_anisotropy``, ``in_plane_direction_deg``,
    ``out_of_plane_angle_deg``, ``out_of_plane_histogram``; ``sample_thickness_um``, ``voxel_um``,
    ``voxels`` (nx, ny, nz), ``source``, ``wall_s``.
    """
    from ..voxels import VoxelImage, from_result, read_image, result_of
    from .orientation import fiber_orientation
    from .pores import pore_structure

    t0 = time.perf_counter()
    if sample not in SAMPLES:
        raise BadInputError(f'unknown sample "{sample}"; allowed: {", ".join(SAMPLES)}', key="--sample")
    if dr is not None and not (isinstance(dr, (int, float)) and 0.05 <= dr <= 10):
        raise BadInputError(f"the pore-radius resolution must be from 0.05 to 10 voxels (got {dr})", key="dr")
    result = result_of(obj, "analyse")
    out: dict = {}
    if result is not None:
        s = result.summary
        top = None
        if sample == "thickness":
            t = s.get("thickness_um")
            top = float(t) * 1e-6 if t else None
        img = from_result(result, voxel_um, device, z_top_m=top, default_per_diameter=DEFAULT_PER_DIAMETER)
        out["porosity_summary"] = s.get("porosity")
    else:
        img = obj if isinstance(obj, VoxelImage) else read_image(obj, voxel_um)
    n_across = min(img.shape[1:]) if img.shape else 0
    if n_across < 4:
        raise BadInputError(f"the image is {n_across} voxels across; pore sizes need a wider sample",
                            key="--voxel-um", file=img.source)
    out.update(pore_structure(img, periodic_z=periodic_z, dr=dr))
    out["sample_thickness_um"] = img.thickness_m * 1e6
    out["sample"] = sample if result is not None else "image"
    orient = {"orientation_tensor": None}
    if result is not None and "fibers/offsets" in result.arrays and len(result["fibers/offsets"]) > 1:
        try:
            orient = fiber_orientation(result)
        except ValueError:
            pass
    out.update(orient)
    if result is not None and out.get("orientation_tensor") is not None:
        out["fiber_diameter_um"] = result.summary.get(mat_diameter_keys(result.summary)[0])  # the mat's
    out["source"] = img.source
    out["wall_s"] = time.perf_counter() - t0
    return out


#: the keys a sweep row takes from :func:`analyze` (scalars only)
SWEEP_KEYS = ("pore_diameter_mean_um", "pore_diameter_median_um", "pore_diameter_d90_um", "pore_diameter_max_um",
              "bubble_point_diameter_um", "in_plane_anisotropy", "out_of_plane_angle_deg")


def sweep_columns(report: dict) -> dict:
    """The scalar columns of an analysis for ``sweep.csv`` (``analyze_``-free names, orientation
    as a_xx, a_yy, a_zz)."""
    row = {k: report.get(k) for k in SWEEP_KEYS}
    row["porosity_voxels"] = report.get("porosity")
    a = report.get("orientation_tensor")
    if a is not None:
        row.update({"a_xx": a[0][0], "a_yy": a[1][1], "a_zz": a[2][2]})
    return row


def plot_analysis(report: dict, path) -> None:
    """One PNG: pore-size distribution, porosity profile, out-of-plane angle distribution (mats)."""
    from ..report import pyplot

    plt = pyplot("analysis plots")
    n = 3 if report.get("out_of_plane_histogram") else 2
    fig, ax = plt.subplots(1, n, figsize=(4.2 * n, 3.6), constrained_layout=True)
    psd = report["pore_size_distribution"]
    e = np.asarray(psd["edges_um"])
    ax[0].bar(e[:-1], psd["volume_fraction"], width=np.diff(e), align="edge", color="#4c72b0")
    for k, ls in (("pore_diameter_median_um", "-"), ("pore_diameter_d90_um", "--"), ("bubble_point_diameter_um", ":")):
        if report.get(k):
            ax[0].axvline(report[k], color="k", ls=ls, lw=1, label=f"{k.replace('pore_diameter_', '').replace('_um', '')} "
                          f"{report[k]:.3g} µm")
    ax[0].set_xlabel("local-thickness pore diameter (µm)")
    ax[0].set_ylabel("pore volume fraction")
    ax[0].legend(fontsize=8)
    prof = report["porosity_profile"]
    ax[1].plot(prof["porosity"], prof["z_um"], color="#55a868")
    ax[1].set_xlabel("porosity of the layer")
    ax[1].set_ylabel("height z (µm)")
    ax[1].set_xlim(0, 1)
    if n == 3:
        h = report["out_of_plane_histogram"]
        e = np.asarray(h["edges_deg"])
        ax[2].bar(e[:-1], h["length_fraction"], width=np.diff(e), align="edge", color="#c44e52")
        ax[2].set_xlabel("out-of-plane angle (°)")
        ax[2].set_ylabel("fibre length fraction")
        ax[2].set_title(f"in-plane anisotropy {report['in_plane_anisotropy']:.3f}", fontsize=9)
    fig.suptitle(f"porosity {report['porosity']:.4f}, voxel {report['voxel_um']:.3g} µm", fontsize=10)
    from ..results import atomic_write_via

    atomic_write_via(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
