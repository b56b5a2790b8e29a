"""``kind = "process"``: a jet whose landing diameter and speed feed a mat (dissertation Figs. 2.13,
3.11): from voltage and distance to thickness and porosity in one run.

The jet runs first (``[jet]``, the jet keys of ``[solver]``); the mat scene is the process scene's
``[domain]``, ``[fibers]`` (with ``diameter_um`` / ``velocity_m_s`` replaced by the jet's values where
``[process]`` says so), ``[spacers]``, ``[solver]`` and ``[output]``, validated as a ``mat`` scene,
so every mat check (domain size against the diameter, the calibration's range, the step budget)
applies to the jet's numbers and names the key that came from the jet.
"""

from __future__ import annotations

from .errors import BadInputError, SimulationError
from .jet import fragment_warning, run_jet
from .kinds import SceneKind, register
from .mat import run_mat
from .memory import check_fits
from .memory import estimate_bytes as scene_bytes
from .results import Result
from .scene import Scene
from .scene.schema import SOLVER_KEYS


def jet_landing(scene: Scene, jet_summary: dict) -> tuple[float, float]:
    """(fibre diameter µm, landing speed m/s) that the mat takes from the jet: the leading bead's; with
    ``[process] jet_output = "stream"`` the medians over the landed stream; with ``"probe"`` the stream's
    mass-weighted means where it crosses the probe plane (``jet.probe_height_mm``); the diameter dry
    (``[process] jet_diameter = "dry"``, the polymer left once the solvent has gone) or wet."""
    pr = scene["process"]
    dry = "_dry" if pr["jet_diameter"] == "dry" else ""
    if pr["jet_output"] == "probe":
        if "probe_speed_m_s" not in jet_summary:
            raise SimulationError(f"process.jet_output = \"probe\": {jet_summary.get('probe_stream_crossings', 0)} "
                                  "bead(s) fed after the start crossed the probe plane within jet.collect_ms of the "
                                  "first landing; collect longer")
        return float(jet_summary[f"probe_diameter{dry}_um"]), float(jet_summary["probe_speed_m_s"])
    if pr["jet_output"] == "stream":
        if "fiber_diameter_median_um" not in jet_summary:
            raise SimulationError(f"process.jet_output = \"stream\": only {jet_summary.get('n_landed', 0)} bead(s) landed "
                                  "within jet.collect_ms; collect longer")
        if jet_summary.get("fragment_fraction", 0.0) > 0.5:  # the medians are a fragment's, not a fibre's
            raise SimulationError(f"process.jet_output = \"stream\": no mat of fragments: {fragment_warning(jet_summary)}")
        return (float(jet_summary[f"fiber_diameter{dry}_median_um"]),
                float(jet_summary["deposition_velocity_median_m_s"]))
    return float(jet_summary[f"fiber_diameter{dry}_um"]), float(jet_summary["deposition_velocity_m_s"])


def mat_scene_of(scene: Scene, diameter_um: float, velocity_m_s: float) -> Scene:
    """The mat scene a process scene deposits, for the jet's fibre diameter (µm) and landing speed
    (m/s) (each used where ``[process]`` says so: ``diameter_from_jet``, ``velocity_from_jet``)."""
    t = {k: dict(v) for k, v in scene.tables.items() if k not in ("jet", "process")}
    t["scene"]["kind"] = "mat"
    t["solver"] = {k: v for k, v in t["solver"].items() if k in SOLVER_KEYS["mat"]}
    pr = scene["process"]
    t["solver"]["integrator"] = pr["mat_integrator"]
    d, v = diameter_um, velocity_m_s
    dd = t.get("fibers.diameters", {})
    if pr["diameter_from_jet"] and dd.get("distribution") == "table":
        raise BadInputError("a table of fibre diameters ([fibers.diameters] distribution = \"table\") fixes the mat's "
                            "diameters, so they cannot come from the jet: set process.diameter_from_jet = false, or use "
                            "distribution = \"lognormal\" (its mean is then the jet's diameter, its sd_um yours)",
                            file=scene.source, key="process.diameter_from_jet")
    if pr["diameter_from_jet"]:
        t["fibers"]["diameter_um"] = d
    if pr["velocity_from_jet"]:
        t["fibers"]["velocity_m_s"] = v
    try:
        return Scene.from_dict(t, scene.source, scene.name)
    except BadInputError as e:
        raise BadInputError(f"{e.message} (the mat of this process scene, with the jet's fibre diameter "
                            f"{d:.3g} µm and landing speed {v:.3g} m/s, [process] jet_output = "
                            f"\"{pr['jet_output']}\", jet_diameter = \"{pr['jet_diameter']}\")",
                            file=scene.source, key=e.key) from None


def jet_scene_of(scene: Scene) -> Scene:
    """The jet scene a process scene spins first."""
    t = {k: dict(scene.tables[k]) for k in ("scene", "jet", "solver", "output")}
    t["scene"]["kind"] = "jet"
    t["solver"] = {k: v for k, v in t["solver"].items() if k in SOLVER_KEYS["jet"]}
    if scene["process"]["jet_dt_safety"] > 0:  # the jet's own step (the mat keeps solver.dt_safety)
        t["solver"]["dt_safety"] = scene["process"]["jet_dt_safety"]
    return Scene.from_dict(t, scene.source, scene.name)


def run_process(scene: Scene, device: str, progress: bool = False) -> Result:
    """Spin the jet, then deposit the mat of its fibres (no checkpoints: the jet is short, the mat is
    rebuilt from it)."""
    jet = run_jet(jet_scene_of(scene), device, progress=progress)
    mat_scene = mat_scene_of(scene, *jet_landing(scene, jet.summary))
    check_fits(mat_scene, device)  # at the jet's diameter (the up-front check used fibers.diameter_um)
    try:
        mat = run_mat(mat_scene, device, progress=progress)
    except SimulationError as e:
        raise SimulationError(f"{e} (the mat of this process scene: fibres of the jet's "
                              f"{mat_scene['fibers']['diameter_um']:.3g} µm at "
                              f"{mat_scene['fibers']['velocity_m_s']:.3g} m/s; see [process])") from None
    clash = ("steps", "engine_s", "n_beads", "integrator")  # the mat's own keys keep these names
    js = {(f"jet_{k}" if k in clash else k): v for k, v in jet.summary.items()}
    # the jet owns fiber_diameter_* in a process (the contract's jet keys: its leading bead, wet); the mat's
    # diameters (what lies in the mat: its rms/min/max/sd and distribution) are mat_fiber_diameter_*
    ms = {(f"mat_{k}" if k.startswith("fiber_diameter") else k): v for k, v in mat.summary.items()}
    summary = {**ms, **js, "mat_fiber_diameter_um": mat_scene["fibers"]["diameter_um"],
               "mat_velocity_m_s": mat_scene["fibers"]["velocity_m_s"]}
    return Result(summary, scene, {**mat.arrays, **jet.arrays}, {**mat.units, **jet.units})


def estimate_bytes(scene: Scene) -> tuple[int, int]:
    """(device bytes, host bytes) of a process run: the larger device need of its jet and its mat
    (they run one after the other), both host needs. The mat is estimated at ``fibers.diameter_um``
    and ``fibers.velocity_m_s`` (the jet's are known only after the jet: :func:`run_process` checks
    the mat again then)."""
    f = scene["fibers"]
    jd, jh = scene_bytes(jet_scene_of(scene))  # each through its own kind's estimate
    md, mh = scene_bytes(mat_scene_of(scene, f["diameter_um"], f["velocity_m_s"]))
    return max(jd, md), jh + mh


KIND = register(SceneKind("process", run_process, estimate_bytes))
