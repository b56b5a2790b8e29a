"""PS spring-constant calibration κ_s(d_f, κ_d) (dissertation ch. 2.4, Eq. 2.15; PHYSICS.md §2).

Eq. 2.16's printed coefficients give κ_s of order 1 for κ_d in 1e8–1e9, nowhere near the values a
bead chain needs, so the package ships its own calibration: ``ps_calibration.json`` holds κ_s found
by ``tools/calibrate_ps.py`` such that the simulated τ matches τ = −1.75 d_f + 25 (Eq. 2.15) at
each (d_f, κ_d); between points κ_s is interpolated in log κ_s against d_f and log κ_d.

One calibration: ``"calibrated"`` is the table found on the dissertation's 1 mm² domains
(``ps_calibration_1mm.json``, Fig. 2.11 at full size), 2–6 µm at κ_d = 1e8, interpolated between
its points and never extrapolated. On domains from ~200 µm up it gives the same caliper τ within
the seed scatter (the finite-size study in docs/calibration.md); smaller domains get a warning.
``"calibrated-1mm"`` is the same table under its former name. ``"calibrated-33df"``
(``ps_calibration.json``) is the earlier table found on 33 d_f domains: a finite-size artefact
(a fibre as long as the domain sags over fewer crossings), kept only to reproduce older results;
no bundled scene uses it.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

from ..errors import BadInputError

TABLE = Path(__file__).with_name("ps_calibration_1mm.json")
#: fibers.spring_N_m_kg value -> its bundled table
TABLES = {"calibrated": TABLE, "calibrated-1mm": TABLE,
          "calibrated-33df": Path(__file__).with_name("ps_calibration.json")}


def tau_experimental(d_um: float) -> float:
    """Eq. 2.15: dimensionless thickness of electrospun PS mats, d_f in µm (fit for 2–6 µm)."""
    return -1.75 * d_um + 25.0


def load_table(name: str = "calibrated"):
    """The points of a bundled table (read once per version of the file: a polydisperse mat asks per fibre)."""
    path = TABLES[name]
    if not path.is_file():
        return []
    return _read_points(path, path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _read_points(path: Path, mtime_ns: int):
    return json.loads(path.read_text())["points"]


def ps_spring_constant(d_um: float, kd: float, source=None, table: str = "calibrated", key_hint: str = "") -> float:
    """κ_s (s⁻²) for a PS fibre of diameter ``d_um`` (µm) and damping ``kd`` (s⁻¹) from the bundled
    table ``table`` ("calibrated" = "calibrated-1mm": 1 mm² domains; "calibrated-33df": 33 d_f);
    ``key_hint`` is added to the out-of-range error (a polydisperse mat's bounds)."""
    pts = load_table(table)
    if not pts:
        raise BadInputError('no PS calibration is bundled; give fibers.spring_N_m_kg explicitly',
                            file=source, key="fibers.spring_N_m_kg")
    kds = sorted({p["kd"] for p in pts})
    ds = sorted({p["d_um"] for p in pts})
    if not (ds[0] - 1e-9 <= d_um <= ds[-1] + 1e-9) or not (kds[0] / 1.001 <= kd <= kds[-1] * 1.001):
        raise BadInputError(
            f'spring_N_m_kg = "{table}" covers d_f in [{ds[0]:g}, {ds[-1]:g}] µm and '
            f"κ_d in [{kds[0]:.3g}, {kds[-1]:.3g}] N·s/(m·kg); got d_f = {d_um:g} µm, κ_d = {kd:.3g}; "
            "it is never extrapolated: give fibers.spring_N_m_kg explicitly" + (f"; {key_hint}" if key_hint else ""),
            file=source, key="fibers.spring_N_m_kg")

    def along_d(kd_value):
        row = sorted((p["d_um"], math.log(p["ks"])) for p in pts if p["kd"] == kd_value)
        for (d0, l0), (d1, l1) in zip(row, row[1:]):
            if d0 - 1e-9 <= d_um <= d1 + 1e-9:
                t = (d_um - d0) / (d1 - d0) if d1 > d0 else 0.0
                return l0 + t * (l1 - l0)
        return row[0][1]

    if len(kds) == 1:
        return math.exp(along_d(kds[0]))
    for k0, k1 in zip(kds, kds[1:]):
        if k0 / 1.001 <= kd <= k1 * 1.001:
            t = (math.log(kd) - math.log(k0)) / (math.log(k1) - math.log(k0))
            return math.exp((1 - t) * along_d(k0) + t * along_d(k1))
    raise AssertionError("unreachable")


#: the smallest domain side, in fibre diameters, from which a straight-fibre mat at the bundled
#: calibration gives a caliper τ within 3 % of its 1 mm² value: measured 300 µm at 3 µm and 500 µm
#: at 5 µm (tools/finite_size.py, docs/calibration.md "Finite size": 3 seeds per size, CPU), i.e. a
#: fibre of ~100 d_f; 200 µm (3 µm) and 300 µm (5 µm) were 5.4 % and 7.8 % thicker.
FINITE_SIZE_MIN_D = 100.0


def finite_size_min_um(d_um: float) -> float:
    """The smallest domain side (µm) of the calibration's domain independence at diameter ``d_um``."""
    return FINITE_SIZE_MIN_D * d_um


#: µm: the smallest domain side at which a spacer medium's thickness was found domain-independent
#: (20 µm spheres at 1 of 8 g/m² among calibrated 3 µm fibres: at 300 µm seeds 1-6 were 18 % thicker on
#: average than at 600 µm, where spacers and fibres-only mats agreed within 1 % on two seeds, as on 1 mm²;
#: docs/filtration.md, "The spacer sign with position-level friction"). Other sizes were not studied.
SPACER_MEDIA_MIN_UM = 600.0


#: curly fibres: the smallest domain side, in spans of the curl (:func:`curl_span_um`), from which the caliper
#: no longer depends on the domain. Measured on Fig. 3.9's curl (0.8 µm PCL, κ_s 5e18, R 60, r 10, a 16 µm: a
#: 172 µm span; tools/finite_size.py --scene pcl-curly-mat, docs/calibration.md "Fig. 3.9c: the finite-size
#: check"): 200 µm (1.16 spans), 300 and 500 µm gave the same caliper within 0.9 %, 100 µm 10-11 % less.
#: Other curls were not studied; the rule scales with the span, the length over which a curl meets itself.
CURLY_FINITE_SIZE_SPANS = 200.0 / 172.0


def curl_span_um(curl: dict, length_um: float = 0.0) -> float:
    """µm: how far across a curly fibre reaches, 2 (R + r + a) for the epitrochoid's full period (``curl`` the
    scene's ``fibers.curl`` table), at most ``length_um`` for a shorter piece of it (0: the full period)."""
    span = 2.0 * (curl["R_um"] + curl["r_um"] + curl["a_um"])
    return min(span, length_um) if length_um > 0 else span


#: curly fibres in flight together (solver.fibers_in_flight): the largest cover, how many curls in flight lie over a
#: point of the collector on average (:func:`curls_in_flight_cover`), below which the mat's excess thickness over a
#: serial one stays within the serial seeds' scatter (sd 0.8 %). Measured on Fig. 3.9's curl at 200 µm against the
#: serial CPU mats of the same seeds (docs/calibration.md, "Curls in flight"): cover 1.48 (2 in flight) +0.9 / +0.5 %
#: on an H200 (seeds 1, 2), +2.6 / +1.0 % on a CPU; cover 2.96 (4) +4.2 / +3.0 % on an H200, +3.3 % on a CPU (seed 1).
#: A property of the curls in flight, not of the device: ~+1.1 % per unit of cover (the least-squares slope through 0).
#: Straight fibres in flight were not found biased (docs/performance.md); other curls and covers were not studied.
CURLS_IN_FLIGHT_MAX_COVER = 1.0


def _in_flight(scene, n_fibers: int) -> int:
    """K: the fibres in flight at once, min(solver.fibers_in_flight, ``n_fibers``)."""
    return min(int(scene["solver"]["fibers_in_flight"]), int(n_fibers))


def curls_in_flight_cover(scene, n_fibers: int) -> float:
    """How many curls in flight lie over a point of the collector on average: K span² / (Lx Ly), K =
    min(solver.fibers_in_flight, ``n_fibers``), span :func:`curl_span_um`; 0 for straight fibres or one in flight."""
    f = scene["fibers"]
    k = _in_flight(scene, n_fibers)
    if f["shape"] != "curly" or k <= 1:
        return 0.0
    lx, ly = scene["domain"]["size_um"]
    return k * curl_span_um(scene["fibers.curl"], f["length_um"]) ** 2 / (lx * ly)


def in_flight_warning(scene, n_fibers: int) -> str | None:
    """The warning for curly fibres in flight together at more than :data:`CURLS_IN_FLIGHT_MAX_COVER` curls over a
    point (:func:`curls_in_flight_cover`; ``n_fibers`` the mat's fibre count); None otherwise."""
    cover = curls_in_flight_cover(scene, n_fibers)
    if cover <= CURLS_IN_FLIGHT_MAX_COVER:
        return None
    k = _in_flight(scene, n_fibers)
    side = min(scene["domain"]["size_um"])
    return (f"{k} curls in flight on a {side:g} µm domain lie {cover:.2g} deep over the collector (more than "
            f"{CURLS_IN_FLIGHT_MAX_COVER:g}): curls landing on curls still moving made Fig. 3.9's mat ~1.1 % thicker "
            f"per curl of cover (+3.5 % at 3; docs/calibration.md, \"Curls in flight\"); use fewer "
            f"solver.fibers_in_flight or a larger domain (the summary says in_flight_warning = true)")


def finite_size_warning(scene) -> str | None:
    """The warning for a straight-fibre mat at a bundled calibration on a domain smaller than
    :func:`finite_size_min_um`, for a spacer medium on one smaller than :data:`SPACER_MEDIA_MIN_UM`, or for
    a curly mat on one smaller than :data:`CURLY_FINITE_SIZE_SPANS` spans of its curl; None otherwise.
    (Straight fibres at an explicit κ_s were not studied.)"""
    f = scene["fibers"]
    side = min(scene["domain"]["size_um"])
    sp = scene["spacers"] if "spacers" in scene else None
    if sp is not None and sp["basis_weight_gsm"] > 0 and side < SPACER_MEDIA_MIN_UM:
        return (f"a {side:g} µm domain is under the {SPACER_MEDIA_MIN_UM:.0f} µm from which a spacer medium's "
                f"thickness was found not to depend on the domain (20 µm spacers among 3 µm fibres; smaller "
                f"domains gave media ~18 % thicker on average, one seed in six a 'tent' of +46-73 %: "
                f"docs/filtration.md): thickness and τ may differ from the full-size values by more (the summary "
                f"says finite_size_warning = true)")
    if f["shape"] == "curly":
        need = CURLY_FINITE_SIZE_SPANS * curl_span_um(scene["fibers.curl"], f["length_um"])
        if side >= need:
            return None
        return (f"a {side:g} µm domain is under the {need:.0f} µm ({CURLY_FINITE_SIZE_SPANS:.2f} spans of this curl) "
                f"from which a curly mat's caliper was found not to depend on the domain (Fig. 3.9's curl: 11 % "
                f"thinner at 100 µm than at 200-500 µm, docs/calibration.md): thickness and τ may differ from the "
                f"full-size values by more (the summary says finite_size_warning = true)")
    if not isinstance(f["spring_N_m_kg"], str) or f["shape"] != "straight":
        return None
    # at the (mean) diameter: the threshold of a spread of diameters was not studied (docs/polydisperse.md)
    need = finite_size_min_um(f["diameter_um"])
    if side >= need:
        return None
    return (f"a {side:g} µm domain is under the {need:.0f} µm from which the calibrated PS mat's thickness no "
            f"longer depends on the domain (within 3 %, docs/calibration.md): thickness and τ may differ from "
            f"the full-size values by more (the summary says finite_size_warning = true)")
