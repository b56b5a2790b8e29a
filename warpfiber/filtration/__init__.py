"""Filtration performance of a fibrous mat (dissertation ch. 4.4, Eqs. 4.1–4.8; PHYSICS.md §3).

Classical single-fibre theory on the measured structure: the fibres' diameter d_f, their solid
volume fraction α and the thickness t give the penetration

    P = exp(−4 α E_Σ t / (π (1 − α) d_f))                                   (Eq. 4.1)
    E_Σ = 1 − (1 − E_D)(1 − E_R)(1 − E_I)                                   (Eq. 4.2)

with the single-fibre efficiencies in :mod:`.single_fiber`, the pressure drop in
:mod:`.pressure_drop`, and the figure of merit Q = −ln P / ΔP (Eq. 4.8). Spacer particles count
only through the fibre-only α (the dissertation neglects their collection and drag; ch. 4.4).

    import warpfiber as wf
    rep = wf.filtration(result, velocity_cm_s=10, particle_nm=[20, 200, 1500])
    rep = wf.filtration(wf.Media(fiber_diameter=3e-6, svf=0.05, thickness=75e-6))
    rep.to_json(); rep.write_csv("eff.csv"); rep.plot("eff.png")
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import BadInputError
from .pressure_drop import PRESSURE_DROP_MODELS, pressure_drop
from .single_fiber import (cunningham, diffusion_coefficient, diffusion_stechkina, impaction_landahl_herrmann,
                           interception_lee_liu, kuwabara)



#: finite ranges of what a user can type (µm, cm/s): the CLI and the API check the same numbers
MEDIA_RANGES = {"fiber_diameter_um": (0.0, 1e4), "thickness_um": (0.0, 1e6), "velocity_cm_s": (0.0, 1e4)}
AIR_RANGES = {"viscosity_Pa_s": (0.0, 1.0), "mean_free_path_m": (0.0, 1e-3), "temperature_K": (0.0, 1e4),
              "particle_density_kg_m3": (0.0, 1e5)}


@dataclass(frozen=True)
class Media:
    """A fibrous filter medium, SI: fibre diameter (m), fibre-only solid volume fraction, thickness (m).
    A polydisperse medium (:meth:`polydisperse`) also has ``diameters`` (m) and their fibre-length
    ``fractions``; its ``fiber_diameter`` is then the length-weighted RMS diameter (see
    :mod:`.polydisperse`)."""

    fiber_diameter: float
    svf: float
    thickness: float
    diameters: tuple = ()
    fractions: tuple = ()

    @classmethod
    def polydisperse(cls, distribution, svf: float, thickness: float, bins: int = 128) -> "Media":
        """A medium of the fibre-diameter ``distribution`` (:class:`.polydisperse.DiameterDistribution`):
        ``fiber_diameter`` its exact RMS (the pressure drop's diameter), the penetration summed over
        ``bins`` equal-probability diameters of a log-normal (the table's own diameters otherwise)."""
        d, f = distribution.discretize(bins)
        return cls(distribution.rms, svf, thickness, tuple(d.tolist()), tuple(f.tolist()))

    def __post_init__(self):
        d_hi, t_hi = MEDIA_RANGES["fiber_diameter_um"][1], MEDIA_RANGES["thickness_um"][1]
        if not (0 < self.fiber_diameter <= d_hi * 1e-6):
            raise BadInputError(f"fibre diameter must be > 0 and <= {d_hi:g} µm, got {self.fiber_diameter * 1e6:g} µm",
                                key="fiber_diameter_um")
        if not (0.0 < self.svf < 1.0):
            raise BadInputError(f"solid volume fraction must be in (0, 1), got {self.svf:g}", key="svf")
        if not (0 <= self.thickness <= t_hi * 1e-6):
            raise BadInputError(f"thickness must be >= 0 and <= {t_hi:g} µm, got {self.thickness * 1e6:g} µm",
                                key="thickness_um")


@dataclass(frozen=True)
class Air:
    """Gas and aerosol constants (the dissertation does not state its own; these are the usual
    values for air at 20 °C, 1 atm and unit-density test aerosol). SI."""

    viscosity_Pa_s: float = 1.81e-5
    mean_free_path_m: float = 66.5e-9
    temperature_K: float = 293.15
    particle_density_kg_m3: float = 1000.0

    def __post_init__(self):
        for k, v in asdict(self).items():
            hi = AIR_RANGES[k][1]
            if not (0 < v <= hi):
                raise BadInputError(f"{k} must be > 0 and <= {hi:g}, got {v:g}", key=k)


DIFFUSION_GUARDS = ("clamp", "none")


@dataclass(frozen=True)
class FiltrationModel:
    """Which correlations are used. ``pressure_drop``: one of PRESSURE_DROP_MODELS;
    ``diffusion_guard``: "clamp" caps each single-fibre efficiency at 1 before the product rule
    (Eq. 4.3's E_D exceeds 1 for Pe ≲ 10, and Lee–Liu's E_R for particles larger than about the
    fibre at high SVF: both are outside the correlations' range), "none" uses them as printed
    (then E_Σ may leave [0, 1] and P is meaningless there)."""

    pressure_drop: str = "kuwabara"
    diffusion_guard: str = "clamp"

    def __post_init__(self):
        if self.pressure_drop not in PRESSURE_DROP_MODELS + ("flow",):
            raise BadInputError(f"pressure-drop model must be one of {', '.join(PRESSURE_DROP_MODELS)}, flow; "
                                f"got {self.pressure_drop!r}", key="pressure_drop")
        if self.diffusion_guard not in DIFFUSION_GUARDS:
            raise BadInputError(f"diffusion guard must be one of {', '.join(DIFFUSION_GUARDS)}; "
                                f"got {self.diffusion_guard!r}", key="diffusion_guard")

    @property
    def name(self) -> str:
        return ("single-fibre theory: Stechkina diffusion, Lee-Liu interception, Landahl-Herrmann impaction, "
                f"Cunningham slip, Kuwabara flow; pressure drop {self.pressure_drop}; "
                f"diffusion guard {self.diffusion_guard}")


@dataclass
class FiltrationReport:
    """Efficiency against particle diameter and the medium's pressure drop. Arrays over particles."""

    media: Media
    velocity: float  # m/s
    particle: np.ndarray  # m
    efficiency: np.ndarray
    penetration: np.ndarray
    figure_of_merit: np.ndarray  # 1/Pa
    pressure_drop: float  # Pa
    mpps: float  # m, most penetrating particle size
    mechanisms: dict = field(default_factory=dict)  # single-fibre E_D, E_R, E_I, E_sum arrays
    model: FiltrationModel = FiltrationModel()
    air: Air = Air()
    source: str | None = None

    def to_json(self) -> dict:
        return {
            "particle_nm": [float(x) for x in self.particle * 1e9],
            "efficiency": [float(x) for x in self.efficiency],
            "penetration": [float(x) for x in self.penetration],
            "figure_of_merit_per_Pa": [float(x) for x in self.figure_of_merit],
            "pressure_drop_Pa": float(self.pressure_drop),
            "mpps_nm": float(self.mpps * 1e9),
            "fiber_diameter_um": self.media.fiber_diameter * 1e6,
            **({"fiber_diameters_um": [d * 1e6 for d in self.media.diameters],
                "fiber_length_fractions": list(self.media.fractions)} if len(self.media.diameters) > 1 else {}),
            "svf": self.media.svf,
            "thickness_um": self.media.thickness * 1e6,
            "velocity_cm_s": self.velocity * 100.0,
            "model": self.model.name,
            "pressure_drop_model": self.model.pressure_drop,
            "air": asdict(self.air),
            "source": self.source,
        }

    def csv_text(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["particle_nm", "efficiency", "penetration", "figure_of_merit_per_Pa", "E_D", "E_R", "E_I",
                    "E_sum"])
        m = self.mechanisms
        for i in range(len(self.particle)):
            w.writerow([f"{self.particle[i] * 1e9:.6g}", f"{self.efficiency[i]:.8g}", f"{self.penetration[i]:.8g}",
                        f"{self.figure_of_merit[i]:.8g}"] + [f"{m[k][i]:.8g}" for k in ("E_D", "E_R", "E_I", "E_sum")])
        return buf.getvalue()

    def write_csv(self, path):
        from ..results import atomic_write_text

        atomic_write_text(path, self.csv_text())

    def plot(self, path):
        """Efficiency and figure of merit vs particle diameter (needs the ``plot`` extra: matplotlib)."""
        from ..errors import NotAvailableError

        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError as e:
            raise NotAvailableError('plots need matplotlib: pip install "warpfiber[plot]"') from e
        from ..results import atomic_write_via

        fig, ax = plt.subplots(figsize=(6, 4))
        ax.semilogx(self.particle * 1e9, self.efficiency * 100, "k-", label="efficiency")
        ax.set_xlabel("particle diameter (nm)")
        ax.set_ylabel("collection efficiency (%)")
        ax2 = ax.twinx()
        ax2.semilogx(self.particle * 1e9, self.figure_of_merit, "b--", label="figure of merit")
        ax2.set_ylabel("figure of merit (1/Pa)", color="b")
        ax.axvline(self.mpps * 1e9, color="0.6", lw=0.8)
        ax.set_title(f"d_f {self.media.fiber_diameter * 1e6:.3g} µm, α {self.media.svf:.3g}, "
                     f"t {self.media.thickness * 1e6:.3g} µm, ΔP {self.pressure_drop:.3g} Pa", fontsize=9)
        fig.tight_layout()
        atomic_write_via(path, lambda tmp: fig.savefig(tmp, format=str(path).rsplit(".", 1)[-1], dpi=150))
        plt.close(fig)


def media_from_result(result, thickness: str = "caliper") -> Media:
    """The fibre-only medium of a mat result: d_f, α_f and t from its summary.

    ``thickness``: "caliper" (the default: the headline ``thickness_um``, the top envelope the
    dissertation's thicknesses are) or "mean" (``thickness_mean_um``, the mean top-surface height);
    α_f is re-expressed over the chosen thickness so α_f t (the fibre volume per area) is what the
    structure holds either way. Results written before the headline changed (no
    ``thickness_definition`` key: their ``thickness_um`` is the mean surface) are read as such.
    """
    s = result.summary
    src = getattr(result, "path", None)
    if s.get("kind") not in ("mat", "process") or not s.get("n_fibers"):
        raise BadInputError(f"filtration needs a fibre mat; this result is kind {s.get('kind')!r} with "
                            f"{s.get('n_fibers', 0)} fibres", file=src)
    if thickness not in ("mean", "caliper"):
        raise BadInputError(f'thickness must be "caliper" or "mean", got {thickness!r}', key="thickness")
    legacy = "thickness_definition" not in s
    mean_key = "thickness_um" if legacy else "thickness_mean_um"
    d_key, dist_key = mat_diameter_keys(s)
    need = ["thickness_um", "svf", d_key, "thickness_caliper_um", mean_key]
    missing = [k for k in need if not isinstance(s.get(k), (int, float)) or isinstance(s.get(k), bool)]
    if missing:
        raise BadInputError(f"the result's summary lacks {', '.join(missing)} (a damaged or hand-edited file); "
                            "rerun the scene", file=src)
    # svf_fibers is over the headline thickness (the mean surface in a legacy file)
    vol_per_area = s.get("svf_fibers", s["svf"]) * s["thickness_um"] * 1e-6
    t = (s["thickness_caliper_um"] if thickness == "caliper" else s[mean_key]) * 1e-6
    if s.get(dist_key, "monodisperse") != "monodisperse":
        d, f = fiber_diameters_of(result)
        return Media(float(np.sqrt(np.dot(f, d * d))), vol_per_area / t, t, tuple(d.tolist()), tuple(f.tolist()))
    return Media(fiber_diameter=s[d_key] * 1e-6, svf=vol_per_area / t, thickness=t)


def mat_diameter_keys(summary: dict) -> tuple[str, str]:
    """The summary keys of the mat's fibre diameter (µm) and diameter distribution: ``fiber_diameter_um`` and
    ``fiber_diameter_distribution`` for a mat; in a process the jet owns ``fiber_diameter_*`` (its leading
    bead, wet), and the mat's are ``mat_fiber_diameter_um`` and ``mat_fiber_diameter_distribution``."""
    pre = "mat_" if summary.get("kind") == "process" else ""
    return pre + "fiber_diameter_um", pre + "fiber_diameter_distribution"


def fiber_diameters_of(result) -> tuple[np.ndarray, np.ndarray]:
    """(diameters m, length fractions) of a polydisperse mat result's deposited fibres: each distinct diameter
    with its share of the fibre length (``fibers/diameter_m`` and ``fibers/length_m``, read from the file if
    the result was loaded without its arrays)."""
    src = getattr(result, "path", None)
    arrays = result.arrays
    if ("fibers/diameter_m" not in arrays or "fibers/length_m" not in arrays) and src is not None:
        import h5py

        with h5py.File(src, "r") as h:
            arrays = {k: h[k][()] for k in ("fibers/diameter_m", "fibers/length_m") if k in h}
    if "fibers/diameter_m" not in arrays or "fibers/length_m" not in arrays:
        raise BadInputError("a polydisperse mat result without fibers/diameter_m and fibers/length_m (a damaged or "
                            "hand-edited file); rerun the scene", file=src)
    d, length = np.asarray(arrays["fibers/diameter_m"], float), np.asarray(arrays["fibers/length_m"], float)
    u, inv = np.unique(d, return_inverse=True)
    w = np.bincount(inv, weights=length)
    return u, w / w.sum()


def single_fiber_efficiencies(media: Media, velocity, particle, air: Air = Air(), model: FiltrationModel = FiltrationModel()):
    """E_D, E_R, E_I and E_Σ (Eq. 4.2) for particle diameters ``particle`` (m) at face velocity (m/s);
    for a polydisperse medium the effective ones at its RMS diameter (:func:`.polydisperse.combine`)."""
    if len(media.diameters) > 1:
        from .polydisperse import combine

        per = [single_fiber_efficiencies(Media(d, media.svf, media.thickness), velocity, particle, air, model)
               for d in media.diameters]
        return combine(per, np.asarray(media.diameters), np.asarray(media.fractions), media.fiber_diameter)
    dp = np.asarray(particle, dtype=float)
    a, df = media.svf, media.fiber_diameter
    ku = kuwabara(a)
    cc = cunningham(dp, air.mean_free_path_m)
    dcoef = diffusion_coefficient(dp, cc, air.temperature_K, air.viscosity_Pa_s)
    pe = velocity * df / dcoef
    ed = diffusion_stechkina(pe, ku)
    er = interception_lee_liu(dp / df, a, ku)
    stk = air.particle_density_kg_m3 * dp ** 2 * cc * velocity / (18.0 * air.viscosity_Pa_s * df)
    ei = impaction_landahl_herrmann(stk)
    if model.diffusion_guard == "clamp":
        ed, er, ei = np.minimum(ed, 1.0), np.minimum(er, 1.0), np.minimum(ei, 1.0)
    es = 1.0 - (1.0 - ed) * (1.0 - er) * (1.0 - ei)
    return {"E_D": ed, "E_R": er, "E_I": ei, "E_sum": es, "Pe": pe, "Stk": stk, "Cc": cc}


#: particle diameters a table may span (nm): from a large molecule to a coarse dust grain
PARTICLE_NM_RANGE = (0.1, 1e6)
#: most particle sizes in one table
PARTICLE_MAX_COUNT = 10_000


def parse_particles(spec) -> np.ndarray:
    """Particle diameters (m) from nm: a list, "a,b,c", "lo:hi" (60 log-spaced) or "lo:hi:n"; each
    within :data:`PARTICLE_NM_RANGE`, at most :data:`PARTICLE_MAX_COUNT` of them."""
    lo_ok, hi_ok = PARTICLE_NM_RANGE
    allowed = (f'"lo:hi" (60 log-spaced), "lo:hi:n" (2 <= n <= {PARTICLE_MAX_COUNT}) or "a,b,c", in nm, each '
               f"between {lo_ok:g} and {hi_ok:g} nm, lo < hi")
    if isinstance(spec, str):
        try:
            if ":" in spec:
                parts = [float(p) for p in spec.split(":")]
                if len(parts) not in (2, 3) or (len(parts) == 3 and not (math.isfinite(parts[2])
                                                                       and parts[2] == int(parts[2]))):
                    raise ValueError
                lo, hi = parts[0], parts[1]
                n = int(parts[2]) if len(parts) == 3 else 60
                if not (lo_ok <= lo < hi <= hi_ok) or not (2 <= n <= PARTICLE_MAX_COUNT):
                    raise ValueError
                vals = np.geomspace(lo, hi, n)
            else:
                vals = np.array([float(p) for p in spec.split(",")])
        except (ValueError, OverflowError):
            raise BadInputError(f"particle sizes must be {allowed}; got {spec!r}", key="--particle-nm") from None
    else:
        vals = np.atleast_1d(np.asarray(spec, dtype=float))
    if (vals.size == 0 or vals.size > PARTICLE_MAX_COUNT or not np.all(np.isfinite(vals))
            or np.any(vals < lo_ok) or np.any(vals > hi_ok)):
        shown = ", ".join(f"{v:g}" for v in vals[:8]) + (", ..." if vals.size > 8 else "")
        raise BadInputError(f"particle sizes must be {allowed}; got [{shown}]", key="--particle-nm")
    return vals * 1e-9


def filtration(obj, velocity_cm_s: float = 10.0, particle_nm="10:5000", air: Air | None = None,
               model: FiltrationModel | None = None, thickness: str = "caliper") -> FiltrationReport:
    """Filtration performance of a mat :class:`~warpfiber.results.Result` or a :class:`Media`.

    ``velocity_cm_s``: face velocity; ``particle_nm``: diameters (see :func:`parse_particles`).
    The most penetrating particle size is searched on a fine grid spanning the requested range,
    independent of how coarse the requested list is.
    """
    air, model = air or Air(), model or FiltrationModel()
    media = obj if isinstance(obj, Media) else media_from_result(obj, thickness)
    v_hi = MEDIA_RANGES["velocity_cm_s"][1]
    if not (0 < velocity_cm_s <= v_hi):
        raise BadInputError(f"face velocity must be > 0 and <= {v_hi:g} cm/s, got {velocity_cm_s:g}",
                            key="velocity_cm_s")
    u = velocity_cm_s * 1e-2
    dp = parse_particles(particle_nm)
    dp_ = np.sort(dp)
    mech = single_fiber_efficiencies(media, u, dp, air, model)
    neg_ln_pen = -log_penetration(media, mech["E_sum"])
    pen = np.exp(-neg_ln_pen)
    if model.pressure_drop == "flow":  # solved on the structure itself (warpfiber.flow), not a cell model
        dpress = _flow_pressure_drop(obj, velocity_cm_s, air)
    else:
        dpress = pressure_drop(model.pressure_drop, media, u, air)
    eff = 1.0 - pen
    # Q = -ln P / ΔP from the exponent itself: a thick medium whose P underflows to 0 keeps a finite Q
    fom = neg_ln_pen / dpress if dpress > 0 else np.full_like(pen, np.nan)
    # MPPS on a fine grid over the requested range, refined by a parabola through the minimum
    lo, hi = (dp_[0], dp_[-1]) if dp_[-1] > dp_[0] else (dp_[0] / 10, dp_[0] * 10)
    fine = np.geomspace(lo, hi, 2001)
    e_fine = single_fiber_efficiencies(media, u, fine, air, model)["E_sum"]
    k = int(np.argmin(e_fine))
    mpps = fine[k]
    if 0 < k < len(fine) - 1:
        y0, y1, y2 = e_fine[k - 1:k + 2]
        den = y0 - 2 * y1 + y2
        if den > 0:
            h = math.log(fine[k + 1] / fine[k])
            mpps = fine[k] * math.exp(0.5 * h * (y0 - y2) / den)
    src = getattr(obj, "path", None)
    return FiltrationReport(media, u, dp, eff, pen, fom, dpress, mpps, mech, model, air,
                            None if src is None else str(src))


def _flow_pressure_drop(obj, velocity_cm_s: float, air: Air, **flow_options) -> float:
    """ΔP (Pa) of a result's structure from the lattice Boltzmann solve at its default voxel."""
    from ..flow import flow
    from ..results import load_result

    if isinstance(obj, Media):
        raise BadInputError("--pressure-drop flow solves the flow through a result's structure: give a result "
                            "file, not --fiber-diameter-um/--svf/--thickness-um", key="--pressure-drop")
    if not obj.arrays and getattr(obj, "path", None):
        obj = load_result(obj.path)
    return flow(obj, velocity_cm_s=velocity_cm_s, viscosity_Pa_s=air.viscosity_Pa_s, **flow_options)["pressure_drop_Pa"]


def log_penetration(media: Media, e_sum):
    """ln P of Eq. 4.1: −4 α E_Σ t / (π (1 − α) d_f)."""
    a = media.svf
    return -4.0 * a * np.asarray(e_sum) * media.thickness / (math.pi * (1.0 - a) * media.fiber_diameter)


def penetration(media: Media, e_sum):
    """Eq. 4.1: P = exp(−4 α E_Σ t / (π (1 − α) d_f))."""
    return np.exp(log_penetration(media, e_sum))


__all__ = ["Air", "FiltrationModel", "FiltrationReport", "Media", "filtration", "media_from_result",
           "parse_particles", "penetration", "single_fiber_efficiencies", "PRESSURE_DROP_MODELS"]
