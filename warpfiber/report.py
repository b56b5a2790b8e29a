"""``warpfiber report DIR``: plots of a sweep's summary keys against its varied keys.

For every summary key asked for (default :data:`DEFAULT_KEYS` that the sweep has) and every varied
key, one PNG: the key's mean over seeds against the varied key, a line per combination of the
other varied keys, error bars one standard deviation across seeds (none with one seed). Numeric
varied keys give a numeric axis, others (shapes, modes) a categorical one. ``index.html`` shows
the plots and the table of means. Needs matplotlib (the ``plot`` extra).
"""

from __future__ import annotations

import csv
import html
import json
import math
from collections import defaultdict
from pathlib import Path

from .errors import BadInputError, WarpfiberError
from .results import atomic_write_text, atomic_write_via
from .safety import hold_outputs

DEFAULT_KEYS = ("thickness_um", "svf", "porosity", "dimensionless_thickness", "basis_weight_gsm",
                "thickness_mean_um", "svf_bulk", "svf_fibers", "max_overlap_frac", "wall_s",
                # columns of ``sweep --filter`` and ``--analyze`` (where the sweep has them)
                "pressure_drop_Pa", "mpps_nm", "figure_of_merit_mpps_per_Pa", "efficiency_mpps",
                "pore_diameter_mean_um", "pore_diameter_d90_um", "bubble_point_diameter_um", "in_plane_anisotropy",
                "flow_pressure_drop_Pa", "flow_permeability_m2")


def _number(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def load_sweep(folder: str | Path) -> tuple[dict, list[dict]]:
    """(plan from ``sweep.json``, rows of ``sweep.csv`` as dicts of strings)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise BadInputError("is a file, not a sweep folder (give the folder `warpfiber sweep -o` wrote)",
                            file=str(folder))
    meta, table = folder / "sweep.json", folder / "sweep.csv"
    if not meta.is_file() or not table.is_file():
        raise BadInputError("not a sweep folder (no sweep.json and sweep.csv; run `warpfiber sweep` first)",
                            file=str(folder))
    try:
        plan = json.loads(meta.read_text(encoding="utf-8"))
        with open(table, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (ValueError, UnicodeDecodeError, csv.Error) as e:
        raise BadInputError(f"a damaged sweep folder ({type(e).__name__}: {e}); rerun the sweep to rebuild it",
                            file=str(folder)) from None
    if not isinstance(plan, dict) or not isinstance(plan.get("vary"), dict):
        raise BadInputError("a damaged sweep folder: sweep.json has no \"vary\" table", file=str(meta))
    return plan, rows


def aggregate(rows: list[dict], x: str, key: str, others: list[str]):
    """{combination of the other varied keys: [(x value, mean, std, n), ...]} over finished runs."""
    groups = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r.get("status") == "failed":
            continue
        y = _number(r.get(key))
        if y is None:
            continue
        groups[tuple(r[o] for o in others)][r[x]].append(y)
    out = {}
    for combo, by_x in groups.items():
        pts = []
        for xv, ys in by_x.items():
            m = sum(ys) / len(ys)
            sd = math.sqrt(sum((y - m) ** 2 for y in ys) / (len(ys) - 1)) if len(ys) > 1 else 0.0
            pts.append((xv, m, sd, len(ys)))
        numeric = all(_number(p[0]) is not None for p in pts)
        pts.sort(key=lambda p: _number(p[0]) if numeric else str(p[0]))
        out[combo] = pts
    return out


def pyplot(what: str = "plots"):
    """matplotlib.pyplot on the Agg backend (files only), or exit 2 naming the extra to install."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise BadInputError(f"{what} need matplotlib: pip install 'warpfiber[plot]'") from None
    return plt


def report(folder: str | Path, keys: list[str] | None = None, out: str | Path | None = None) -> list[Path]:
    """Write the plots and ``index.html`` into ``out`` (default ``folder/report``); returns the files
    (``index.html`` last)."""
    plt = pyplot("reports")
    plan, rows = load_sweep(folder)
    varied = [k for k in plan["vary"] if k != "scene.seed"]
    if not rows:
        raise BadInputError("the sweep has no finished runs yet", file=str(Path(folder) / "sweep.csv"))
    present = set(rows[0])
    if keys:
        missing = [k for k in keys if k not in present]
        if missing:
            cand = sorted(k for k in present if _number(rows[0].get(k)) is not None)
            raise BadInputError(f"no summary key {', '.join(missing)} in this sweep; numeric keys: {', '.join(cand)}",
                                key="--keys")
    else:
        keys = [k for k in DEFAULT_KEYS if k in present]
    out = Path(out) if out else Path(folder) / "report"
    with hold_outputs([out], folders=True):  # checks the folder before its lock is made
        out.mkdir(exist_ok=True)
        return _write_report(plt, out, plan, rows, keys, varied, Path(folder))


def _pictures(out: Path, rows, varied, folder: Path, width: int = 240) -> list[tuple[Path, str]]:
    """A top view of the first finished run of each sweep point (mats and dust cakes), as
    ``picture_<run>.png`` in ``out``; (file, caption) pairs. A run whose file cannot be read or drawn
    is left out of the pictures, not the report."""
    from .render import render, write_png
    from .results import load_result

    done, pics = set(), []
    for r in rows:
        point = tuple(str(r.get(k, "")) for k in varied)
        if point in done or r.get("status") not in ("done", "resumed"):
            continue
        src = folder / "runs" / f"{r['run']}.h5"
        try:
            res = load_result(src)
            if res.summary.get("kind") not in ("mat", "dust", "process"):
                continue
            path = out / f"picture_{r['run']}.png"
            write_png(path, render(res, view="top", width=width, device="cpu"))
        except WarpfiberError:
            continue
        done.add(point)
        pics.append((path, ", ".join(f"{k.split('.')[-1]}={r.get(k)}" for k in varied) + f" (seed {r.get('seed')})"))
    return pics


def _write_report(plt, out: Path, plan, rows, keys, varied, folder: Path | None = None) -> list[Path]:
    """The plots, the pictures and index.html of :func:`report` into the locked folder ``out``."""
    files = []
    for key in keys:
        for x in varied:
            others = [o for o in varied if o != x]
            series = aggregate(rows, x, key, others)
            if not series:
                continue
            fig, ax = plt.subplots(figsize=(5.5, 4))
            for combo, pts in sorted(series.items()):
                numeric = all(_number(p[0]) is not None for p in pts)
                xs = [_number(p[0]) if numeric else str(p[0]) for p in pts]
                label = ", ".join(f"{o.split('.')[-1]}={v}" for o, v in zip(others, combo)) or None
                ax.errorbar(xs, [p[1] for p in pts], yerr=[p[2] for p in pts], marker="o", capsize=3, label=label)
            ax.set_xlabel(x)
            ax.set_ylabel(key)
            n_seeds = plan.get("seeds", 1)
            ax.set_title(f"{key} vs {x}" + (f" (mean ± sd, {n_seeds} seeds)" if n_seeds > 1 else ""), fontsize=9)
            if len(series) > 1:
                ax.legend(fontsize=7)
            fig.tight_layout()
            path = out / f"{key}_vs_{x.replace('.', '_')}.png"
            atomic_write_via(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
            plt.close(fig)
            files.append(path)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in ["run", "seed", *varied, "status", *keys])
    body = "\n".join("<tr>" + "".join(f"<td>{html.escape(str(r.get(c, '')))}</td>"
                                      for c in ["run", "seed", *varied, "status", *keys]) + "</tr>" for r in rows)
    imgs = "\n".join(f'<figure><img src="{p.name}" alt="{p.stem}"><figcaption>{p.stem}</figcaption></figure>'
                     for p in files)
    pics = _pictures(out, rows, varied, folder) if folder is not None else []
    files += [p for p, _ in pics]
    gallery = "\n".join(f'<figure><img src="{p.name}" alt="{html.escape(c)}" width="240"><figcaption>'
                        f'{html.escape(c)}</figcaption></figure>' for p, c in pics)
    if gallery:
        gallery = "<h2>What each point built (top views)</h2>\n" + gallery
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>warpfiber sweep report</title>
<style>body{{font-family:sans-serif;margin:1.5em}} figure{{display:inline-block;margin:.5em}}
table{{border-collapse:collapse;font-size:80%}} td,th{{border:1px solid #ccc;padding:2px 6px}}</style></head>
<body><h1>Sweep report</h1>
<p>{len(rows)} runs; varied: {html.escape(", ".join(varied))}; seeds per point: {plan.get("seeds", 1)}.</p>
{imgs}
{gallery}
<h2>Runs</h2><table><tr>{head}</tr>
{body}
</table></body></html>
"""
    index = out / "index.html"
    atomic_write_text(index, page)
    return files + [index]
