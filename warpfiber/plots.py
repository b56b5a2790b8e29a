"""Figures of one result (``warpfiber plot``): the SVF profile against height, the top-surface height
map, and a one-page summary (a rendered top view, the profile and the key numbers). Needs matplotlib
(the ``plot`` extra)."""

from __future__ import annotations

import numpy as np

from .errors import BadInputError

WHAT = ("summary", "profile", "heightmap")
SUMMARY_KEYS = (("thickness_um", "thickness (µm)"), ("svf", "SVF"), ("porosity", "porosity"),
                ("dimensionless_thickness", "τ = tρ/W"), ("basis_weight_gsm", "basis weight (g/m²)"),
                ("fiber_diameter_um", "fibre diameter (µm)"), ("n_fibers", "fibres"), ("n_bodies", "bodies"),
                ("max_overlap_frac", "max overlap / contact"), ("engine_s", "engine time (s)"))


def _profile(ax, res):
    if "profile/svf" not in res.arrays:
        raise BadInputError("the result has no SVF profile (a jet?)", file=str(res.path or "result"))
    z, svf = np.asarray(res["profile/z_um"]), np.asarray(res["profile/svf"])
    ax.plot(svf, z, color="#4c72b0")
    t = res.summary.get("thickness_um")
    if t:
        ax.axhline(t, color="0.4", ls="--", lw=0.8, label=f"thickness {t:.3g} µm")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_xlabel("solid volume fraction")
    ax.set_ylabel("height z (µm)")
    ax.set_xlim(left=0)


def _heightmap(ax, res, fig):
    if "surface/height_m" not in res.arrays:
        raise BadInputError("the result has no top-surface height map (a jet?)", file=str(res.path or "result"))
    hm = np.asarray(res["surface/height_m"]) * 1e6
    lx, ly = (float(v) * 1e6 for v in res["domain/size_m"])
    im = ax.imshow(hm.T, origin="lower", extent=(0, lx, 0, ly), cmap="viridis")
    fig.colorbar(im, ax=ax, label="top-surface height (µm)", shrink=0.85)
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")


def plot_result(result, path, what: str = "summary", device: str = "auto") -> None:
    """Write the figure ``what`` (summary | profile | heightmap) of ``result`` (a Result or file) to ``path``."""
    from .report import pyplot
    from .results import Result, atomic_write_via, load_result

    if what not in WHAT:
        raise BadInputError(f'unknown figure "{what}"; allowed: {", ".join(WHAT)}', key="--what")
    plt = pyplot("plots")
    res = result if isinstance(result, Result) else load_result(result)
    s = res.summary
    if what == "profile":
        fig, ax = plt.subplots(figsize=(4.5, 5), constrained_layout=True)
        _profile(ax, res)
    elif what == "heightmap":
        fig, ax = plt.subplots(figsize=(6, 5), constrained_layout=True)
        _heightmap(ax, res, fig)
    else:
        from .render import render

        fig = plt.figure(figsize=(12, 4.6), constrained_layout=True)
        gs = fig.add_gridspec(1, 3, width_ratios=[1.15, 0.8, 0.9])
        ax0 = fig.add_subplot(gs[0])
        if s.get("kind") in ("mat", "dust", "process"):
            img = render(res, view="top", width=640, device=device)
            lx, ly = (float(v) * 1e6 for v in res["domain/size_m"])
            ax0.imshow(np.asarray(img), extent=(0, lx, 0, ly))
            ax0.set_xlabel("x (µm)")
            ax0.set_ylabel("y (µm)")
            ax0.set_title("top view (colour: fibre or body)", fontsize=9)
            _profile(fig.add_subplot(gs[1]), res)
        else:
            img = render(res, view="side", width=640, device=device)
            ax0.imshow(np.asarray(img))
            ax0.set_axis_off()
            ax0.set_title("the jet's last path (side)", fontsize=9)
        ax2 = fig.add_subplot(gs[2])
        ax2.set_axis_off()
        lines = [f"{s.get('scene', '') or (res.scene.name if res.scene else '')}  ({s.get('kind')})", ""]
        for k, name in SUMMARY_KEYS:
            v = s.get(k)
            if v is not None and v != "":
                lines.append(f"{name:<24}{v:.4g}" if isinstance(v, float) else f"{name:<24}{v}")
        ax2.text(0.0, 1.0, "\n".join(lines), va="top", family="monospace", fontsize=9)
    fmt = str(path).rsplit(".", 1)[-1].lower()
    atomic_write_via(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110))
    plt.close(fig)
