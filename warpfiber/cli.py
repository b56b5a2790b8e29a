"""The ``warpfiber`` command line (contract: run, info, scenes, export, filter, bench, sweep; and report,
analyze, flow, render, plot).

Exit status: 0 success; 2 bad input (one paragraph naming the file, key path and what is
allowed, never a traceback); 1 a failure inside the simulation, or a command not available yet.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys

from ._version import __version__
from .errors import BadInputError, WarpfiberError
from .safety import check_outputs, check_plot_path, hold_outputs

# Commands whose implementation lands with a later issue: name -> issue number.
NOT_YET: dict[str, int] = {}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's default also exits 2; keep the message to one line
        print(f"{self.prog}: error: {message} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(2)


def _number(lo: float | None = None, hi: float | None = None, lo_open: bool = False, integer: bool = False,
            hi_open: bool = False):
    """An argparse ``type``: a finite number (an integer if ``integer``) in [lo, hi] (a bound excluded
    if ``lo_open``/``hi_open``); argparse turns the error into "argument --opt: must be ... (got ...)",
    exit 2."""
    kind = "an integer" if integer else "a number"
    bounds = []
    if lo is not None:
        bounds.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        bounds.append(f"{'<' if hi_open else '<='} {hi:g}")
    desc = kind + (" " + " and ".join(bounds) if bounds else "")

    def convert(text: str):
        shown = text if len(text) <= 40 else f"{text[:20]}... ({len(text)} characters)"
        try:
            v = int(text) if integer else float(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {desc} (got {shown!r})") from None
        ok = (math.isfinite(v) and (lo is None or (v > lo if lo_open else v >= lo))
              and (hi is None or (v < hi if hi_open else v <= hi)))
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {desc} (got {shown})")
        return v

    convert.__name__ = kind.split()[-1]
    return convert


def _parser() -> argparse.ArgumentParser:
    from .export import SLAB_MB_RANGE, SUBSTRATE_UM_MAX, VOXEL_UM_RANGE
    from .filtration import AIR_RANGES, MEDIA_RANGES

    p = _Parser(prog="warpfiber", description="Virtual electrospun fibre mats, spacer media and dust cakes.")
    p.add_argument("--version", action="version", version=f"warpfiber {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="show the Python traceback of an internal error (default: saved to a log file)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run a scene (path or bundled name) and write HDF5")
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="result file (default: [output] path or <scene name>.h5)")
    r.add_argument("--device", default="auto", help="auto | cpu | cuda:N (default auto)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scene key (value read as TOML); repeatable")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON line last")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    r.add_argument("--resume", action="store_true",
                   help="continue from OUT.h5.ckpt, the checkpoint an interrupted run left (same scene)")

    i = sub.add_parser("info", help="the summary of a result file")
    i.add_argument("result")
    i.add_argument("--json", action="store_true")

    sub.add_parser("scenes", help="list the bundled scenes")

    e = sub.add_parser("export", help="geometry for CFD meshing and voxel solvers",
                       description="One closed surface (stl, obj, ply) or a voxel volume (vti, raw, xdmf, "
                                   "tiff) of the solids of a mat or dust result.")
    e.add_argument("result", help="a mat or dust result file (.h5)")
    e.add_argument("-o", "--output", required=True, help="file to write; the format follows its suffix")
    e.add_argument("--format", help="stl | obj | ply | vti | raw | xdmf | tiff (default: from the suffix)")
    e.add_argument("--voxel-um", type=_number(*VOXEL_UM_RANGE), help="voxel / mesh grid size in µm (default: the scene's "
                   "output.voxel_um, else the thinnest solid's diameter / 4 for volumes, / 8 for meshes)")
    e.add_argument("--units", default="um", help="coordinates written in um (default) or m")
    e.add_argument("--box-um", help="clip to the box x0,y0,z0,x1,y1,z1 (µm); default the periodic tile")
    e.add_argument("--no-periodic", action="store_true",
                   help="do not fill the box with periodic images (solids as deposited, cut by the box)")
    e.add_argument("--substrate-um", type=_number(0.0, SUBSTRATE_UM_MAX), default=0.0, help="add the collector as a slab this thick")
    e.add_argument("--split", action="store_true", help="one solid per body type (files NAME_fibers.stl, "
                   "named solids in ASCII STL, labels in volumes)")
    e.add_argument("--ascii", action="store_true", help="ASCII STL instead of binary")
    e.add_argument("--device", default="auto", help="device for the distance field: auto | cpu | cuda:N")
    e.add_argument("--slab-mb", type=_number(*SLAB_MB_RANGE), default=256.0, help="memory bound of one slab (default 256 MB)")
    e.add_argument("--json", action="store_true", help="print the export report as one JSON object")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    f = sub.add_parser("filter", help="filtration efficiency, pressure drop and figure of merit of a mat",
                       description="From a mat result file, or from --fiber-diameter-um, --svf and --thickness-um.")
    f.add_argument("result", nargs="?", help="a mat result file (.h5)")
    f.add_argument("--fiber-diameter-um", type=_number(0.0, MEDIA_RANGES["fiber_diameter_um"][1], lo_open=True))
    f.add_argument("--fiber-diameters-um", metavar="D1,D2,...",
                   help="a polydisperse medium: its fibre diameters (with --fiber-length-fractions or --fiber-mass-fractions)")
    f.add_argument("--fiber-length-fractions", metavar="F1,F2,...", help="fibre-length fraction of each diameter")
    f.add_argument("--fiber-mass-fractions", metavar="F1,F2,...", help="mass fraction of each diameter")
    f.add_argument("--fiber-diameter-lognormal-um", metavar="MEAN,SD",
                   help="a polydisperse medium: log-normal diameters (length-weighted mean and sd, µm)")
    f.add_argument("--svf", type=_number(0.0, 1.0, lo_open=True, hi_open=True), help="fibre solid volume fraction, in (0, 1)")
    f.add_argument("--thickness-um", type=_number(0.0, MEDIA_RANGES["thickness_um"][1]))
    f.add_argument("--velocity-cm-s", type=_number(0.0, MEDIA_RANGES["velocity_cm_s"][1], lo_open=True), default=10.0,
                   help="face velocity (default 10)")
    f.add_argument("--particle-nm", default="10:5000",
                   help='particle diameters: "lo:hi" (60 log-spaced), "lo:hi:n" or "a,b,c" (default 10:5000)')
    f.add_argument("--pressure-drop", default="kuwabara", help="kuwabara (default, Eq. 4.6) | davies | pich | ksf | "
                   "flow (solved on the result's structure, warpfiber flow)")
    f.add_argument("--diffusion-guard", default="clamp",
                   help="clamp (default: each single-fibre efficiency capped at 1) | none")
    f.add_argument("--thickness", default="caliper",
                   help="from a result: caliper (default: the headline thickness_um, the top envelope a "
                        "micrometer reads) | mean (the mean top-surface height)")
    f.add_argument("--air-viscosity-Pa-s", type=_number(0.0, AIR_RANGES["viscosity_Pa_s"][1], lo_open=True),
                   default=1.81e-5)
    f.add_argument("--mean-free-path-nm", type=_number(0.0, AIR_RANGES["mean_free_path_m"][1] * 1e9, lo_open=True),
                   default=66.5)
    f.add_argument("--temperature-K", type=_number(0.0, AIR_RANGES["temperature_K"][1], lo_open=True), default=293.15)
    f.add_argument("--particle-density-kg-m3", type=_number(0.0, AIR_RANGES["particle_density_kg_m3"][1], lo_open=True),
                   default=1000.0)
    f.add_argument("--csv", help="also write the table to this CSV file")
    f.add_argument("--plot", help="also plot efficiency and figure of merit (png/pdf/svg; needs matplotlib)")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    b = sub.add_parser("bench", help="throughput and speed-against-error figures")
    b.add_argument("--device", default="auto")
    b.add_argument("--json", action="store_true", help="print one JSON object {cases: [...]}")
    b.add_argument("--quick", action="store_true", help="small cases (about a minute on a laptop CPU)")
    b.add_argument("-o", "--output", help="also write the JSON to this file")
    b.add_argument("--plot", help="also plot throughput against error per case (png/pdf/svg; needs matplotlib)")
    s = sub.add_parser("sweep", help="parameter sweep on a Dask cluster (local by default)",
                       description="Run SCENE over the grid of --vary values (or the zipped lists), each "
                                   "run a Dask task; DIR/sweep.csv gets a row per run; rerunning resumes.")
    s.add_argument("scene", help="scene file or bundled name")
    s.add_argument("--vary", action="append", default=[], metavar="KEY.PATH=V1,V2,...",
                   help="values of one key (TOML each; a TOML array of values for values with commas); repeatable")
    s.add_argument("--zip", action="store_true", help="pair the --vary lists element by element (same length)")
    s.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="fixed override for every run; repeatable")
    s.add_argument("--seeds", type=_number(1, 10_000, integer=True), default=1, help="seeds per point: the scene's seed, +1, ... (default 1)")
    s.add_argument("--scheduler", default="local", help="local (a LocalCluster here, default) or a scheduler address")
    s.add_argument("--workers", type=_number(1, 4096, integer=True), help="local workers (default: one per GPU, else one per core)")
    s.add_argument("--device", default="auto", help="auto (one GPU per worker where there are GPUs) | cpu | cuda:N")
    s.add_argument("--batch", type=_number(1, 100_000, integer=True), default=1, help="runs per Dask task (default 1; more for many small scenes)")
    s.add_argument("-o", "--output", metavar="DIR",
                   help="sweep folder (created; resumed if present; default <scene name>-sweep)")
    s.add_argument("--filter", action="store_true",
                   help="add pressure drop, figure of merit, MPPS and efficiencies to each row (mats)")
    s.add_argument("--filter-particle-nm", default="100,300,1000",
                   help="with --filter: particle sizes (nm) whose efficiency gets a column (default 100,300,1000)")
    s.add_argument("--filter-velocity-cm-s", type=_number(0.0, 1000.0, lo_open=True), default=10.0,
                   help="with --filter: face velocity (default 10 cm/s)")
    s.add_argument("--filter-pressure-drop", default="kuwabara", help="with --filter: kuwabara | davies | pich | ksf")
    s.add_argument("--analyze", action="store_true",
                   help="add pore sizes, bubble point and the orientation tensor's diagonal to each row")
    s.add_argument("--analyze-voxel-um", type=_number(*VOXEL_UM_RANGE), help="with --analyze: voxel size (µm)")
    s.add_argument("--flow", action="store_true",
                   help="add the structure-resolved permeability and pressure drop (warpfiber flow) to each row")
    s.add_argument("--flow-voxel-um", type=_number(*VOXEL_UM_RANGE), help="with --flow: voxel size (µm)")
    s.add_argument("--json", action="store_true", help="print the table as one JSON object {rows: [...]}")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    an = sub.add_parser("analyze", help="pore sizes, bubble point, porosity profile and fibre orientation",
                        description="Pore structure of a mat or dust result, or of a voxel image (TIFF stack with "
                                    "pages along z, VTI, raw + .raw.json, HDF5/XDMF; nonzero = solid), and the fibre "
                                    "orientation tensor of a mat.")
    an.add_argument("input", help="a result file (.h5) or a voxel image")
    an.add_argument("--voxel-um", type=_number(*VOXEL_UM_RANGE),
                    help="voxel size in µm (default: the thinnest solid's diameter / 4; an image's own size)")
    an.add_argument("--sample", default="thickness",
                    help="result slab: thickness (default: z from 0 to the summary's thickness_um) | top (to the highest solid)")
    an.add_argument("--periodic-z", action="store_true", help="the image tiles along z too (a unit cell)")
    an.add_argument("--device", default="auto", help="device for voxelizing a result: auto | cpu | cuda:N")
    an.add_argument("--plot", help="also write a PNG: pore-size distribution, porosity profile, orientation")
    an.add_argument("--json", action="store_true", help="print one JSON object")
    fl = sub.add_parser("flow", help="permeability and pressure drop solved on the structure (lattice Boltzmann)",
                        description="Steady Stokes flow along z through a mat or dust result, or a voxel image "
                                    "(TIFF pages along z, VTI, raw + .raw.json, HDF5/XDMF; nonzero = solid), periodic "
                                    "in x and y, with fluid buffers before and after (docs/flow.md).")
    fl.add_argument("input", help="a result file (.h5) or a voxel image")
    fl.add_argument("--voxel-um", type=_number(*VOXEL_UM_RANGE),
                    help="voxel size in µm (default: the thinnest solid's diameter / 6; an image's own size)")
    fl.add_argument("--velocity-cm-s", type=_number(1e-6, 1e4), default=10.0, help="face velocity (default 10)")
    fl.add_argument("--viscosity-Pa-s", type=_number(1e-7, 1e3), default=1.81e-5, help="default air at 20 °C")
    fl.add_argument("--periodic-z", action="store_true", help="the sample tiles along z (a unit cell): no buffers")
    fl.add_argument("--buffer-voxels", type=_number(0, 10_000, integer=True), help="fluid layers each side (default nz/10, >= 4)")
    fl.add_argument("--tol", type=_number(1e-6, 0.1), default=1e-5, help="convergence tolerance on the flow rate (default 1e-5)")
    fl.add_argument("--max-steps", type=_number(1, 10**9, integer=True), default=2_000_000)
    fl.add_argument("--device", default="auto", help="auto | cpu | cuda:N")
    fl.add_argument("-o", "--output", help="also write the velocity (m/s) and pressure (Pa) fields as VTI")
    fl.add_argument("--json", action="store_true", help="print one JSON object")
    fl.add_argument("--quiet", action="store_true", help="no progress bar")
    rd = sub.add_parser("render", help="a picture of a result, ray-cast from its solids (PNG)",
                        description="Ray-cast the fibres, spacers, dust or jet path of a result into an RGBA PNG "
                                    "(alpha 0 where nothing is hit; docs/render.md).")
    rd.add_argument("result", help="a result file (.h5)")
    rd.add_argument("-o", "--output", required=True, help="PNG file to write")
    rd.add_argument("--view", default="top", help="top (default) | oblique | side | section")
    rd.add_argument("--width", type=_number(1, 16384, integer=True), default=1024, help="pixels (default 1024)")
    rd.add_argument("--height", type=_number(1, 16384, integer=True), help="pixels (default: the view's aspect)")
    rd.add_argument("--color-by", default="fiber", help="fiber (default) | height | kind | diameter")
    rd.add_argument("--box-um", help="show only x0,y0,z0,x1,y1,z1 (µm); default the periodic tile")
    rd.add_argument("--section-um", type=_number(-1e7, 1e7), help="height of the section view (default half the thickness)")
    rd.add_argument("--flat", action="store_true", help="flat colours: no light, no depth cue")
    rd.add_argument("--device", default="auto", help="auto | cpu | cuda:N")
    rd.add_argument("--json", action="store_true", help="print the timings and sizes as one JSON object")
    pl = sub.add_parser("plot", help="figures of a result: SVF profile, height map, one-page summary (PNG)")
    pl.add_argument("result", help="a result file (.h5)")
    pl.add_argument("-o", "--output", required=True, help="PNG file to write")
    pl.add_argument("--what", default="summary", help="summary (default) | profile | heightmap")
    pl.add_argument("--device", default="auto", help="device of the picture in the summary")
    rp = sub.add_parser("report", help="plots of a sweep's summary keys against its varied keys (needs matplotlib)")
    rp.add_argument("sweep_dir", metavar="DIR", help="a folder written by warpfiber sweep")
    rp.add_argument("--keys", help="summary keys to plot, comma-separated (default: the main deposit keys)")
    rp.add_argument("-o", "--output", help="report folder (default DIR/report)")
    return p


def _print_summary(summary: dict, out=sys.stdout):
    width = max(len(k) for k in summary)
    for k, v in summary.items():
        if isinstance(v, float):
            v = f"{v:.6g}"
        print(f"{k:<{width}}  {v}", file=out)


def _scene_file(scene) -> str | None:
    """The file a scene was read from (an input no output may overwrite), if it is a real file."""
    src = getattr(scene, "source", None)
    return src if src and os.path.isfile(src) else None


def _cmd_run(args) -> int:
    from .checkpoint import checkpoint_path
    from .runner import run, supports_checkpoints
    from .scene import load_scene

    scene = load_scene(args.scene)
    if args.overrides:
        scene = scene.with_overrides(args.overrides)
    out_key = "-o" if args.output else ("output.path" if scene["output"]["path"] else "scene.name")
    out = args.output or scene["output"]["path"] or f"{scene.name}.h5"
    ckpt = checkpoint_path(out)
    outputs = [(out, out_key), (ckpt, "checkpoint (-o + .ckpt)")]
    mesh = scene["output"]["mesh"]
    if mesh:
        from .export import check_target, planned_files

        check_target(mesh)
        outputs += [(f, "output.mesh") for f in planned_files(mesh, key="output.mesh")]
    # every output is checked, and none may be an input, before a long run, not after it
    check_outputs(outputs, [_scene_file(scene)])
    with hold_outputs([out, mesh or None]):
        if args.resume and not ckpt.is_file() and not args.quiet:
            print(f"warpfiber run: no checkpoint {ckpt}; starting from the beginning", file=sys.stderr)
        if ckpt.is_file() and not args.resume:
            print(f"warpfiber run: replacing the checkpoint {ckpt} of an earlier run (use --resume to continue it)",
                  file=sys.stderr)
        try:
            result = run(scene, device=args.device, progress=not args.quiet, checkpoint=ckpt, resume=args.resume)
        except KeyboardInterrupt:
            if ckpt.is_file() and supports_checkpoints(scene):
                print(f"warpfiber run: interrupted; checkpoint kept in {ckpt}: continue with the same command and "
                      "--resume", file=sys.stderr)
                return 130
            raise
        result.save(out)
        if ckpt.is_file():
            ckpt.unlink()  # the result is safely saved
        if mesh:
            from .export import export

            rep = export(result, mesh, device=args.device, progress=not args.quiet)
            if not args.quiet:
                print(f"exported {', '.join(rep['files'])} ({rep['wall_s']:.3g} s)", file=sys.stderr)
    if not args.quiet:
        _print_summary({**result.summary, "output": str(out)}, out=sys.stdout if not args.json else sys.stderr)
    if args.json:
        print(result.summary_json())
    return 0


def _cmd_info(args) -> int:
    from .results import load_result

    res = load_result(args.result, arrays=False)
    if args.json:
        print(res.summary_json())
    else:
        _print_summary(res.summary)
    return 0


def _cmd_scenes(args) -> int:
    from .scene import bundled_scenes, load_scene

    for name, path in bundled_scenes().items():
        sc = load_scene(path)
        desc = sc["scene"]["description"].splitlines()[0] if sc["scene"]["description"] else ""
        print(f"{name:<22} {sc.kind:<8} {desc}")
    return 0


def _cmd_bench(args) -> int:
    from .bench import print_table, run_bench
    from .device import resolve_device
    from .results import atomic_write_text

    if args.plot:
        check_plot_path(args.plot, "--plot")
    check_outputs([(path, key) for path, key in ((args.output, "-o"), (args.plot, "--plot")) if path])
    def document(rows, complete, sections):
        # a non-finite number (a case that failed: its row says why) is written as null, not as invalid JSON
        safe = [{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()} for r in rows]
        return json.dumps({"cases": safe, "complete": complete, "sections_done": sections,
                           "warpfiber_version": __version__}, allow_nan=False)

    done: list[str] = []
    kept: list[dict] = []

    def keep(rows, section):
        # each section's rows reach -o as soon as they exist: a bench stopped half-way (Ctrl-C, a time limit)
        # keeps what it measured, marked "complete": false
        done.append(section)
        kept[:] = rows
        if args.output:
            atomic_write_text(args.output, document(rows, False, done))

    with hold_outputs([args.output, args.plot]):
        try:
            rows = run_bench(resolve_device(args.device), quick=args.quick, progress=keep)
        except KeyboardInterrupt:
            if args.output and kept:
                print(f"warpfiber bench: interrupted; {len(kept)} rows of {len(done)} sections kept in {args.output} "
                      '("complete": false)', file=sys.stderr)
                return 130
            raise
        if args.plot:
            from .bench import plot_speed_vs_error

            plot_speed_vs_error(rows, args.plot)
        doc = document(rows, True, done)
        if args.output:
            atomic_write_text(args.output, doc)
    if args.json:
        print(doc)
    else:
        print_table(rows, sys.stdout)
    return 0


def _parse_box(text: str) -> list[float]:
    """``--box-um x0,y0,z0,x1,y1,z1`` (µm) as six floats; range checks follow in the export."""
    try:
        box = [float(v) for v in text.split(",")]
    except ValueError:
        raise BadInputError(f'--box-um takes six numbers "x0,y0,z0,x1,y1,z1" in µm (got "{text[:80]}")',
                            key="--box-um") from None
    return box


def _cmd_export(args) -> int:
    from .export import export

    box = _parse_box(args.box_um) if args.box_um else None
    with hold_outputs([args.output]):  # export() checks its numbers and every file it writes, first
        rep = export(args.result, args.output, format=args.format, voxel_um=args.voxel_um, units=args.units,
                     box_um=box, periodic=not args.no_periodic, substrate_um=args.substrate_um, split=args.split,
                     ascii=args.ascii, device=args.device, slab_mb=args.slab_mb, progress=not args.quiet)
    if args.json:
        print(json.dumps(rep, allow_nan=False))
    else:
        _print_summary({k: (", ".join(map(str, v)) if isinstance(v, list) else v) for k, v in rep.items()
                        if not isinstance(v, dict)})
    return 0


def _cmd_sweep(args) -> int:
    from .sweep import sweep

    filt = {"particle_nm": args.filter_particle_nm, "velocity_cm_s": args.filter_velocity_cm_s,
            "pressure_drop": args.filter_pressure_drop} if args.filter else None
    analysis = {"voxel_um": args.analyze_voxel_um} if args.analyze else None
    flow = {"voxel_um": args.flow_voxel_um} if args.flow else None
    res = sweep(args.scene, args.vary, args.output, seeds=args.seeds, sets=args.overrides, zip_lists=args.zip,
                scheduler=args.scheduler, n_workers=args.workers, device=args.device, batch=args.batch,
                progress=not args.quiet, filter=filt, analyze=analysis, flow=flow)
    if args.json:
        print(json.dumps({"rows": res.rows, "csv": str(res.csv_path)}, default=str))
    elif not args.quiet:
        print(f"{len(res)} runs ({res.n_resumed} resumed, {res.n_failed} failed) -> {res.csv_path}")
    for r in res.rows:
        if r.get("status") == "failed":
            print(f"warpfiber sweep: run {r['run']} failed: {r.get('error')}", file=sys.stderr)
    return 1 if res.n_failed else 0


def _cmd_report(args) -> int:
    from .report import report

    keys = [k.strip() for k in args.keys.split(",")] if args.keys else None
    files = report(args.sweep_dir, keys=keys, out=args.output)
    n_pics = sum(p.name.startswith("picture_") for p in files)
    print(f"{len(files) - 1 - n_pics} plots, {n_pics} pictures and {files[-1]}")
    return 0


def _cmd_analyze(args) -> int:
    from .analysis.analyze import analyze, plot_analysis

    if args.plot:
        check_plot_path(args.plot, "--plot")
        check_outputs([(args.plot, "--plot")], [args.input])
    rep = analyze(args.input, voxel_um=args.voxel_um, device=args.device, periodic_z=args.periodic_z,
                  sample=args.sample)
    if args.plot:
        with hold_outputs([args.plot]):
            plot_analysis(rep, args.plot)
    if args.json:
        print(json.dumps(rep, allow_nan=False))
        return 0
    print(f"{rep['source']}: {rep['voxels'][0]}×{rep['voxels'][1]}×{rep['voxels'][2]} voxels of "
          f"{rep['voxel_um']:.4g} µm, sample {rep['sample_thickness_um']:.4g} µm thick")
    rows = [("porosity (voxels)", rep["porosity"], ""), ("porosity (summary)", rep.get("porosity_summary"), ""),
            ("pore diameter mean", rep["pore_diameter_mean_um"], "µm"),
            ("pore diameter median", rep["pore_diameter_median_um"], "µm"),
            ("pore diameter d90", rep["pore_diameter_d90_um"], "µm"),
            ("largest pore", rep["pore_diameter_max_um"], "µm"),
            ("bubble-point pore", rep["bubble_point_diameter_um"], "µm"),
            ("in-plane anisotropy", rep.get("in_plane_anisotropy"), ""),
            ("out-of-plane angle (mean)", rep.get("out_of_plane_angle_deg"), "°")]
    for name, v, unit in rows:
        if v is not None:
            print(f"  {name:<26} {v:.4g} {unit}".rstrip())
    a = rep.get("orientation_tensor")
    if a is not None:
        print("  orientation tensor (rows x, y, z):")
        for row in a:
            print("    " + "  ".join(f"{x:+.4f}" for x in row))
    return 0


def _cmd_flow(args) -> int:
    from .flow import flow

    rep = flow(args.input, voxel_um=args.voxel_um, velocity_cm_s=args.velocity_cm_s, viscosity_Pa_s=args.viscosity_Pa_s,
               device=args.device, periodic_z=args.periodic_z, buffer_voxels=args.buffer_voxels, tol=args.tol,
               max_steps=args.max_steps, fields=args.output, progress=not (args.quiet or args.json))
    for w in rep["warnings"]:
        print(f"warpfiber flow: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(rep, allow_nan=False))
        return 0 if rep["converged"] else 1
    nx, ny, nz = rep["voxels"]
    print(f"{rep['source']}: {nx}×{ny}×{nz} voxels of {rep['voxel_um']:.4g} µm (+{rep['buffer_voxels']} buffer layers "
          f"each side), {rep['steps']} steps, residual {rep['residual']:.2e}, {rep['mlups']:.3g} MLUPS on {rep['device']}")
    print(f"  permeability            {rep['permeability_m2']:.5g} m²")
    print(f"  pressure drop           {rep['pressure_drop_Pa']:.5g} Pa at {rep['velocity_cm_s']:g} cm/s over "
          f"{rep['sample_thickness_um']:.4g} µm (SVF {rep['svf']:.4g})")
    print(f"  Reynolds number         {rep['reynolds_number']:.3g} ({rep['reynolds_length']})")
    if rep["knudsen_number"] is not None:
        print(f"  Knudsen number 2λ/d_f   {rep['knudsen_number']:.3g}")
    if rep["slip_note"]:
        print(f"  note: {rep['slip_note']}")
    return 0 if rep["converged"] else 1


def _cmd_render(args) -> int:
    from .render import render, write_png

    if not str(args.output).lower().endswith(".png"):
        raise BadInputError("render writes PNG: give a .png file", key="-o", file=str(args.output))
    check_outputs([(args.output, "-o")], [args.result])
    box = _parse_box(args.box_um) if args.box_um else None
    img = render(args.result, view=args.view, width=args.width, height=args.height, color_by=args.color_by,
                 box_um=box, section_um=args.section_um, device=args.device, shading=not args.flat)
    with hold_outputs([args.output]):
        write_png(args.output, img)
    if args.json:
        print(json.dumps({**img.info, "file": str(args.output)}))
    else:
        i = img.info
        print(f"{args.output}: {i['width']}×{i['height']} px ({i['pixel_um']:.3g} µm/px), {i['n_primitives']} solids, "
              f"BVH {i['bvh_s']:.3g} s, rays {i['cast_s']:.3g} s on {i['device']}")
    return 0


def _cmd_plot(args) -> int:
    from .plots import plot_result

    check_plot_path(args.output, "-o")
    check_outputs([(args.output, "-o")], [args.result])
    with hold_outputs([args.output]):
        plot_result(args.result, args.output, what=args.what, device=args.device)
    print(f"{args.output}")
    return 0


def _floats(text: str, key: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise BadInputError(f'{key} takes comma-separated numbers (got "{text[:80]}")', key=key) from None
    if not all(math.isfinite(v) for v in vals):
        raise BadInputError(f"{key} takes finite numbers (got {text[:80]})", key=key)
    return vals


def _diameter_distribution(args):
    """The polydisperse options of ``filter`` as a DiameterDistribution, or None."""
    from .filtration.polydisperse import DiameterDistribution

    if args.fiber_length_fractions and args.fiber_mass_fractions:
        raise BadInputError("give length or mass fractions, not both", key="--fiber-mass-fractions")
    if (args.fiber_length_fractions or args.fiber_mass_fractions) and not args.fiber_diameters_um:
        raise BadInputError("fractions need --fiber-diameters-um", key="--fiber-diameters-um")
    if args.fiber_diameters_um and args.fiber_diameter_lognormal_um:
        raise BadInputError("give a table or a log-normal, not both", key="--fiber-diameter-lognormal-um")
    if args.fiber_diameters_um:
        d = _floats(args.fiber_diameters_um, "--fiber-diameters-um")
        frac = args.fiber_length_fractions or args.fiber_mass_fractions
        w = _floats(frac, "--fiber-length-fractions") if frac else None
        return DiameterDistribution.table([v * 1e-6 for v in d], w, by="mass" if args.fiber_mass_fractions else "length")
    if args.fiber_diameter_lognormal_um:
        v = _floats(args.fiber_diameter_lognormal_um, "--fiber-diameter-lognormal-um")
        if len(v) != 2:
            raise BadInputError("--fiber-diameter-lognormal-um takes MEAN,SD in µm", key="--fiber-diameter-lognormal-um")
        return DiameterDistribution.lognormal(v[0] * 1e-6, v[1] * 1e-6)
    return None


def _cmd_filter(args) -> int:
    from .filtration import Air, FiltrationModel, Media, filtration
    from .results import load_result

    dist = _diameter_distribution(args)
    given = [args.fiber_diameter_um if dist is None else dist, args.svf, args.thickness_um]
    if args.result and any(g is not None for g in given):
        raise BadInputError("give either a result file or --fiber-diameter-um/--svf/--thickness-um, not both")
    if args.fiber_diameter_um is not None and dist is not None:
        raise BadInputError("give one of --fiber-diameter-um and a distribution (--fiber-diameters-um or "
                            "--fiber-diameter-lognormal-um)", key="--fiber-diameter-um")
    if args.result:
        obj = load_result(args.result, arrays=args.pressure_drop == "flow")
    elif all(g is not None for g in given) and dist is not None:
        obj = Media.polydisperse(dist, args.svf, args.thickness_um * 1e-6)
    elif all(g is not None for g in given):
        obj = Media(args.fiber_diameter_um * 1e-6, args.svf, args.thickness_um * 1e-6)
    else:
        raise BadInputError("give a result file, or all of --fiber-diameter-um, --svf and --thickness-um")
    air = Air(args.air_viscosity_Pa_s, args.mean_free_path_nm * 1e-9, args.temperature_K,
              args.particle_density_kg_m3)
    model = FiltrationModel(args.pressure_drop, args.diffusion_guard)
    if args.plot:
        check_plot_path(args.plot, "--plot")
    check_outputs([(path, key) for path, key in ((args.csv, "--csv"), (args.plot, "--plot")) if path],
                  [args.result])
    rep = filtration(obj, args.velocity_cm_s, args.particle_nm, air=air, model=model, thickness=args.thickness)
    with hold_outputs([args.csv, args.plot]):
        if args.plot:  # first: it is the one that can still fail (matplotlib missing), leaving no CSV behind
            rep.plot(args.plot)
        if args.csv:
            rep.write_csv(args.csv)
    if args.json:
        print(json.dumps(rep.to_json(), allow_nan=False))
        return 0
    m = rep.media
    print(f"fibre diameter {m.fiber_diameter * 1e6:.4g} µm, fibre SVF {m.svf:.4g}, thickness "
          f"{m.thickness * 1e6:.4g} µm, face velocity {args.velocity_cm_s:g} cm/s")
    print(f"pressure drop {rep.pressure_drop:.4g} Pa ({model.pressure_drop}); most penetrating particle "
          f"{rep.mpps * 1e9:.4g} nm")
    print(f"{'d_p (nm)':>10} {'efficiency':>11} {'penetration':>12} {'FOM (1/Pa)':>11}")
    for d, e, p_, q in zip(rep.particle, rep.efficiency, rep.penetration, rep.figure_of_merit):
        print(f"{d * 1e9:10.4g} {e:11.5f} {p_:12.4e} {q:11.4g}")
    return 0


def _save_traceback(command: str, argv) -> str | None:
    """Write the current exception's traceback to a log file; its path, or None if none could be written.
    The folder is $WARPFIBER_LOG_DIR, else warpfiber-logs in the system's temporary folder."""
    import tempfile
    import time
    import traceback

    folder = os.environ.get("WARPFIBER_LOG_DIR") or os.path.join(tempfile.gettempdir(), "warpfiber-logs")
    try:
        os.makedirs(folder, exist_ok=True)
        path = os.path.join(folder, f"warpfiber-{command}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log")
        with open(path, "w", encoding="utf-8") as f:
            f.write(f"warpfiber {__version__}, python {sys.version.split()[0]}\n")
            f.write(f"command: warpfiber {' '.join(map(str, argv if argv is not None else sys.argv[1:]))}\n\n")
            traceback.print_exc(file=f)
        return path
    except OSError:
        return None


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text if len(text) <= 300 else text[:297] + "..."


def main(argv=None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as e:  # a usage error (2), --help or --version (0): a status, as every other outcome
        return e.code if isinstance(e.code, int) else 2
    if args.command in NOT_YET:
        print(f"warpfiber {args.command}: not available yet in warpfiber {__version__} "
              f"(planned in issue {NOT_YET[args.command]}).", file=sys.stderr)
        return 1
    handler = {"run": _cmd_run, "info": _cmd_info, "scenes": _cmd_scenes, "filter": _cmd_filter,
               "bench": _cmd_bench, "export": _cmd_export, "sweep": _cmd_sweep,
               "report": _cmd_report, "analyze": _cmd_analyze, "flow": _cmd_flow, "render": _cmd_render,
               "plot": _cmd_plot}[args.command]
    debug = args.debug or os.environ.get("WARPFIBER_DEBUG", "") not in ("", "0")
    previous = _terminate_as_interrupt()
    try:
        return handler(args)
    except WarpfiberError as e:
        print(f"warpfiber {args.command}: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print(f"warpfiber {args.command}: interrupted; no result written", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # e.g. `warpfiber scenes | head`: stdout closed early
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except MemoryError:
        print(f"warpfiber {args.command}: error: out of memory (the machine could not hold this case; try a smaller "
              "domain, a larger --voxel-um or a machine with more memory)", file=sys.stderr)
        return 1
    except OSError as e:  # the system refused a read or write mid-command (disk full, a file removed)
        if debug:
            raise
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"warpfiber {args.command}: error: {where}{e.strerror or _one_line(e)} (the system refused a "
              "read or write; nothing half-written was left under an output name)", file=sys.stderr)
        return 1
    except Exception as e:  # a bug: one line and a saved traceback, never a traceback on the terminal
        if debug:
            raise
        log = _save_traceback(args.command, argv)
        where = f"the traceback is in {log}" if log else "no log could be written"
        print(f"warpfiber {args.command}: internal error: {type(e).__name__}: {_one_line(e)}. This is a bug in "
              f"warpfiber, not in your input: {where}; rerun with --debug to print it, and please report it.",
              file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, a batch scheduler's preemption), handled as Ctrl-C: temporaries removed, locks
    released, a run's checkpoint kept for ``--resume``."""


def _terminate_as_interrupt():
    """Route SIGTERM to :class:`Terminated` for the command's lifetime; the previous handler, or None
    where signals cannot be set (not the main thread)."""
    def handler(signum, frame):
        raise Terminated()

    try:
        return signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):  # not the main thread of the main interpreter
        return None


if __name__ == "__main__":
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    raise SystemExit(main())
