"""Scene files (TOML) validated into a frozen :class:`Scene`.

A scene is a mapping ``table -> key -> value`` (``fibers.curl`` is a nested table). Validation
checks every key against :mod:`warpfiber.scene.schema`: unknown tables and keys are rejected with
the closest valid name, types and ranges are checked, defaults are filled in, and only the tables
the scene's kind needs are kept. ``--set`` overrides go through the same path.
"""

from __future__ import annotations

import copy
import difflib
import math
import os
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..errors import BadInputError
from ..safety import check_input_file
from .schema import (AUTO_RESOLVED_LATER, INTEGRATORS, KIND_TABLES, LIST_MAX, SOLVER_KEYS, solver_table, OPTIONAL_TABLES,
                     REQUIRED, TABLES, Key)

__all__ = ["Scene", "load_scene", "bundled_scenes", "bundled_scene_dir", "parse_set", "parse_sets", "unique_keys",
           "to_toml"]


def bundled_scene_dir() -> Path:
    """Folder of the bundled scene files (the ``warpfiber.scenes`` package data)."""
    from .. import scenes

    return Path(list(scenes.__path__)[0])


def bundled_scenes() -> dict[str, Path]:
    """Bundled scenes, name -> path."""
    return {p.stem: p for p in sorted(bundled_scene_dir().glob("*.toml"))}


def _closest(name: str, options) -> str:
    m = difflib.get_close_matches(name, list(options), n=1, cutoff=0.5)
    return f' (did you mean "{m[0]}"?)' if m else ""


def show_value(value: Any) -> str:
    """A value as a message shows it: short, plain Python (no numpy reprs), huge integers by size."""
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", 1) == 0:
        value = value.item()  # numpy scalar
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**15:
        return f"an integer of {len(str(abs(value)))} digits"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        inner = ", ".join(show_value(v) for v in value[:6])
        return "[" + inner + (", ..." if len(value) > 6 else "") + "]"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_value(key: Key, value: Any, path: str, file) -> Any:
    def bad(msg=None):
        raise BadInputError(msg or f"got {show_value(value)}; allowed: {key.allowed()}", file=file, key=path)

    if key.type is bool:
        if not isinstance(value, bool):
            bad()
        return value
    if key.type is str:
        if not isinstance(value, str):
            bad()
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:  # a lone surrogate: no file format can store it
            bad("not valid Unicode text (it holds a lone surrogate code point)")
        if key.choices and value not in key.choices:
            bad(f'unknown value "{value}"{_closest(value, key.choices)}; allowed: {key.allowed()}')
        return value
    if key.type == "vec2":
        if (not isinstance(value, list) or len(value) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            bad()
        try:
            vals = [float(v) for v in value]
        except OverflowError:  # an integer beyond any float
            bad()
        if not all(math.isfinite(v) and v > 0 and (key.hi is None or v <= key.hi) for v in vals):
            bad()
        return vals
    if key.type == "list":
        if (not isinstance(value, list) or len(value) > LIST_MAX or (not value and key.default != [])
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            bad()
        try:
            vals = [float(v) for v in value]
        except OverflowError:
            bad()
        if not all(math.isfinite(v) and (v > key.lo if key.lo_open else v >= key.lo) and v <= key.hi for v in vals):
            bad()
        return vals
    # numbers (possibly with string choices)
    if isinstance(value, str):
        if value in key.choices:
            return value
        bad()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        bad()
    if key.type is int:
        if isinstance(value, float):
            if not (math.isfinite(value) and value.is_integer()):
                bad()
            value = int(value)
    else:
        try:
            value = float(value)
        except OverflowError:  # an integer beyond any float
            bad()
    if isinstance(value, float) and not math.isfinite(value):
        bad()
    if key.lo is not None and (value < key.lo or (key.lo_open and value == key.lo)):
        bad()
    if key.hi is not None and (value > key.hi or (key.hi_open and value == key.hi)):
        bad()
    return value


def _flatten_tables(raw: Mapping, file) -> dict[str, dict]:
    """TOML document -> {"fibers": {...}, "fibers.curl": {...}, ...}; rejects unknown tables."""
    out: dict[str, dict] = {}
    for tname, tval in raw.items():
        if not isinstance(tval, dict):
            raise BadInputError(
                f'top-level key "{tname}" must be a table like [{tname}]; allowed tables: '
                + ", ".join(sorted(t for t in TABLES if "." not in t)), file=file, key=tname)
        if tname not in TABLES:
            raise BadInputError(
                f'unknown table [{tname}]{_closest(tname, TABLES)}; allowed tables: '
                + ", ".join(sorted(TABLES)), file=file, key=tname)
        body = {}
        for k, v in tval.items():
            sub = f"{tname}.{k}"
            if isinstance(v, dict) and sub == "fibers.diameter_um":
                body[k] = v  # a distribution written inline: _inline_diameters
            elif isinstance(v, dict):
                if sub not in TABLES:
                    raise BadInputError(f"unknown table [{sub}]{_closest(sub, TABLES)}", file=file, key=sub)
                out[sub] = dict(v)
            else:
                body[k] = v
        out[tname] = body
    _inline_diameters(out, file)
    return out


#: the keys of an inline ``fibers.diameter_um = {...}`` and the [fibers.diameters] keys they stand for
_INLINE_DIAMETERS = {"mean": None, "sd": "sd_um", "values": "values_um", "weights": "weights", "by": "weights_by",
                     "min": "min_um", "max": "max_um"}


def _inline_diameters(tables: dict[str, dict], file, merge: bool = False) -> None:
    """``fibers.diameter_um = {mean = 3, sd = 0.5}`` (log-normal) or ``{values = [2, 4], weights = [1, 1]}``
    (a table) as ``fibers.diameter_um`` (the mean; a table's is derived) plus a [fibers.diameters] table,
    in place: the stored scene holds only the table form. ``merge`` (--set): keys of an existing
    [fibers.diameters] the inline form does not give are kept."""
    f = tables.get("fibers")
    if not isinstance(f, dict) or not isinstance(f.get("diameter_um"), dict):
        return
    v = dict(f.pop("diameter_um"))
    bad = [k for k in v if k not in _INLINE_DIAMETERS]
    if bad or ("values" in v) == ("mean" in v):
        raise BadInputError(f"an inline diameter distribution is {{mean = 3, sd = 0.5}} (log-normal; also min, max) or "
                            f"{{values = [2, 4], weights = [1, 1]}} (a table; also by = \"mass\", min, max); got "
                            f"{show_value(v)}", file=file, key="fibers.diameter_um")
    if "fibers.diameters" in tables and not merge:
        raise BadInputError("give the distribution either inline in fibers.diameter_um or as [fibers.diameters], not "
                            "both", file=file, key="fibers.diameter_um")
    d = {k: x for k, x in tables.get("fibers.diameters", {}).items() if k not in ("sd_um", "values_um", "weights")}
    d["distribution"] = "table" if "values" in v else "lognormal"
    if "mean" in v:
        f["diameter_um"] = v.pop("mean")
    d.update({_INLINE_DIAMETERS[k]: x for k, x in v.items()})
    tables["fibers.diameters"] = d


def _validate(tables: dict[str, dict], file, name_hint: str) -> dict[str, dict]:
    scene_t = tables.get("scene")
    if scene_t is None or "kind" not in scene_t:
        raise BadInputError('every scene needs [scene] kind = "mat" | "dust" | "jet" | "process"',
                            file=file, key="scene.kind")
    kind = _check_value(TABLES["scene"]["kind"], scene_t["kind"], "scene.kind", file)
    allowed = KIND_TABLES[kind]
    for t in tables:
        if t not in allowed:
            raise BadInputError(
                f'a "{kind}" scene has no table [{t}]; its tables are: ' + ", ".join(allowed),
                file=file, key=t)
    out: dict[str, dict] = {}
    for t in allowed:
        given = tables.get(t)
        if given is None:
            if t not in OPTIONAL_TABLES:
                # Required tables with all-default keys may be left out too, unless a key is required.
                if any(k.default is REQUIRED for k in TABLES[t].values()):
                    raise BadInputError(f"table [{t}] is required for a {kind} scene", file=file, key=t)
            if t in ("spacers", "fibers.curl", "fibers.diameters"):
                continue  # only carried when the scene uses them
            given = {}
        schema = solver_table(kind) if t == "solver" else TABLES[t]
        for k in given:
            if k not in schema:
                if t == "solver" and k in TABLES["solver"]:
                    homes = [kd for kd, keys in SOLVER_KEYS.items() if k in keys and kd != "process"]
                    raise BadInputError(
                        f'"{k}" is a [solver] key of {" and ".join(homes)} scenes, not of a {kind} scene; the '
                        f"[solver] keys of a {kind} scene: " + ", ".join(schema), file=file, key=f"{t}.{k}")
                raise BadInputError(
                    f'unknown key "{k}"{_closest(k, schema)}; keys of [{t}]: ' + ", ".join(schema),
                    file=file, key=f"{t}.{k}")
        vals = {}
        for k, spec in schema.items():
            if k in given:
                vals[k] = _check_value(spec, given[k], f"{t}.{k}", file)
            elif spec.default is REQUIRED:
                raise BadInputError(f"missing required key; allowed: {spec.allowed()}", file=file, key=f"{t}.{k}")
            else:
                vals[k] = copy.deepcopy(spec.default)
        out[t] = vals
    if not out["scene"]["name"]:
        out["scene"]["name"] = safe_name(name_hint)
    _check_name(out["scene"]["name"], file)
    _cross_checks(out, file, tables)
    return out


#: characters a scene name may not hold: it names the default output file (<name>.h5) in the
#: working folder, so no path separators, no control characters, no leading dot
_NAME_MAX = 100


def _name_problem(name: str) -> str | None:
    if not name:
        return "is empty"
    if len(name) > _NAME_MAX:
        return f"is longer than {_NAME_MAX} characters"
    if any(c in name for c in "/\\") or name in (".", ".."):
        return "holds a path separator (/ or \\) or is . or .."
    if name.startswith("."):
        return "starts with a dot (a hidden file)"
    if not name.isprintable():
        return "holds a control character"
    if any(c in name for c in '<>:"|?*'):
        return 'holds one of < > : " | ? * (not allowed in file names on every system)'
    return None


def safe_name(hint: str) -> str:
    """A usable scene name from a file stem: unusable characters become "_"."""
    out = "".join(c if (c.isprintable() and c not in '/\\<>:"|?*') else "_" for c in str(hint))
    out = out.lstrip(".")[:_NAME_MAX]
    return out or "scene"


def _check_name(name: str, file) -> None:
    why = _name_problem(name)
    if why:
        raise BadInputError(f"the name {show_value(name)} {why}; a scene's name is the stem of its default output "
                            "file (<name>.h5 in the working folder): put folders in -o or output.path", file=file,
                            key="scene.name")


def _cross_checks(t: dict[str, dict], file, given: Mapping | None = None) -> None:
    """Checks that involve several keys (``given``: the tables as written, before defaults)."""
    kind = t["scene"]["kind"]
    if "solver" in t and kind in INTEGRATORS:
        allowed = INTEGRATORS[kind]
        integ = t["solver"]["integrator"]
        if integ == "auto" and kind in AUTO_RESOLVED_LATER:
            pass  # chosen from the stiffness by the kind's config
        elif integ == "auto":
            t["solver"]["integrator"] = allowed[0]
        elif integ not in allowed:
            raise BadInputError(f'a {kind} scene integrates with one of {", ".join(map(repr, ("auto",) + allowed))}'
                                f' ("auto" = {allowed[0]!r}); got {integ!r}', file=file, key="solver.integrator")
    if "fibers" in t:
        f = t["fibers"]
        if f["shape"] == "curly" and "fibers.curl" not in t:
            t["fibers.curl"] = {k: s.default for k, s in TABLES["fibers.curl"].items()}
        if f["shape"] != "curly" and "fibers.curl" in t:
            raise BadInputError(f'[fibers.curl] (its keys R_um, r_um, a_um) is only used with fibers.shape = "curly"; '
                                f'this scene\'s fibres are "{f["shape"]}"', file=file, key="fibers.curl")
        if "fibers.diameters" in t:
            _diameter_checks(t, file, (given or {}).get("fibers", {}).get("diameter_um"))
        if "domain" in t:
            lx, ly = t["domain"]["size_um"]
            d = largest_diameter_um(t)
            if min(lx, ly) < 8 * d:  # the contact reach (3.15 d) must stay under half the domain
                raise BadInputError(f"the domain must be at least 8 fibre diameters ({8 * d:g} µm) wide; got "
                                    f"{lx:g} x {ly:g} µm", file=file, key="domain.size_um")
            if f["shape"] == "straight" and f["length_um"] > min(lx, ly):
                raise BadInputError(
                    f"a straight fibre of {f['length_um']:g} µm exceeds the shorter domain side {min(lx, ly):g} µm; "
                    "a periodic fibre longer than the domain would overlap its own image (curly fibres, "
                    "which have self-contact, may be longer)",
                    file=file, key="fibers.length_um")
            if 0 < f["length_um"] < 3 * d:
                raise BadInputError(f"a fibre needs at least 3 beads: length >= {3 * d:g} µm",
                                    file=file, key="fibers.length_um")
    if "jet" in t and t["jet"]["probe_height_mm"] * 0.1 >= t["jet"]["distance_cm"]:
        raise BadInputError(f"the probe plane ({t['jet']['probe_height_mm']:g} mm above the collector) must lie "
                            f"below the nozzle ({t['jet']['distance_cm']:g} cm)", file=file, key="jet.probe_height_mm")
    if "jet" in t and t["jet"]["probe_height_mm"] > 0 and t["jet"]["collect_ms"] <= 0:
        raise BadInputError("jet.probe_height_mm > 0 measures the stream crossing the plane within jet.collect_ms of "
                            "the first landing: set jet.collect_ms > 0 (e.g. 1)", file=file, key="jet.probe_height_mm")
    if "jet" in t and t["jet"]["stream_start"] == "steady" and t["jet"]["collect_ms"] <= 0:
        raise BadInputError('jet.stream_start = "steady" starts a stream window of jet.collect_ms one flight after the '
                            "first landing: set jet.collect_ms > 0 (e.g. 3), or jet.stream_start = \"landing\"",
                            file=file, key="jet.stream_start")
    if "jet" in t and t["jet"]["initial_length_um"] * 1e-4 >= t["jet"]["distance_cm"]:
        raise BadInputError(f"the starting jet ({t['jet']['initial_length_um']:g} µm) must be shorter than the "
                            f"nozzle-to-collector distance ({t['jet']['distance_cm']:g} cm)", file=file,
                            key="jet.initial_length_um")
    if "jet" in t:
        _charge_check(t["jet"], file)
        jt = t["jet"]
        if jt["top_closure"] == "jetspin" and (jt["feed"] != "drawn" or jt["insertion_check"] != "step"):
            raise BadInputError('jet.top_closure = "jetspin" is JETSPIN\'s closure of the drawn feed, checked every step: '
                                f'it needs jet.feed = "drawn" (got "{jt["feed"]}") and jet.insertion_check = "step" '
                                f'(got "{jt["insertion_check"]}")', file=file, key="jet.top_closure")
    if "process" in t and t["process"]["jet_output"] == "stream" and t["jet"]["collect_ms"] <= 0:
        raise BadInputError('process.jet_output = "stream" takes the medians of the beads landed within '
                            "jet.collect_ms of the first: set jet.collect_ms > 0 (e.g. 1)", file=file,
                            key="process.jet_output")
    if "process" in t and t["process"]["jet_output"] == "probe" and t["jet"]["probe_height_mm"] <= 0:
        raise BadInputError('process.jet_output = "probe" takes the stream where it crosses the probe plane: set '
                            "jet.probe_height_mm > 0 (e.g. 5) and jet.collect_ms > 0", file=file,
                            key="process.jet_output")
    if "dust" in t and t["dust"]["shape"] == "brick" and t["dust"]["aspect_ratio"] < 2:
        raise BadInputError("bricks need aspect_ratio >= 2", file=file, key="dust.aspect_ratio")


def largest_diameter_um(t: Mapping) -> float:
    """µm: the largest fibre diameter a validated scene's tables ``t`` can hold (a table's largest value, the upper
    bound of a log-normal, else fibers.diameter_um; an unbounded log-normal's draws are checked at build time)."""
    f, dd = t["fibers"], t.get("fibers.diameters")
    if not dd or dd["distribution"] == "monodisperse":
        return f["diameter_um"]
    if dd["distribution"] == "table":
        hi = dd["max_um"] or math.inf
        return max(v for v in dd["values_um"] if v <= hi)
    return dd["max_um"] or f["diameter_um"]


def _diameter_checks(t: dict, file, given_mean=None) -> None:
    """[fibers.diameters]: a table's values and weights agree, its mean is fibers.diameter_um (derived, or
    checked where both are given: ``given_mean``), the bounds hold some of it."""
    f, dd = t["fibers"], t["fibers.diameters"]
    key = "fibers.diameters"
    lo, hi = dd["min_um"], dd["max_um"] or math.inf
    if lo >= hi:
        raise BadInputError(f"min_um ({lo:g}) must be below max_um ({hi:g})", file=file, key=f"{key}.min_um")
    if dd["distribution"] == "table":
        vals, w = dd["values_um"], dd["weights"] or [1.0] * len(dd["values_um"])
        if not vals:
            raise BadInputError('distribution = "table" needs values_um, e.g. [2.0, 4.0]', file=file,
                                key=f"{key}.values_um")
        if len(w) != len(vals):
            raise BadInputError(f"give one weight per diameter ({len(vals)} values_um, {len(w)} weights) or none "
                                "(equal weights)", file=file, key=f"{key}.weights")
        keep = [(v, x) for v, x in zip(vals, w) if lo <= v <= hi and x > 0]
        if not keep:
            raise BadInputError(f"no diameter of values_um with a weight > 0 lies within [min_um, max_um] = [{lo:g}, "
                                f"{hi:g}] µm", file=file, key=f"{key}.values_um")
        from ..filtration.polydisperse import length_fractions

        # the mean is by length, as every fibre is equally long
        vk = [v for v, _ in keep]
        mean = float(sum(v * x for v, x in zip(vk, length_fractions(vk, [x for _, x in keep], dd["weights_by"]))))
        if isinstance(given_mean, (int, float)) and abs(given_mean - mean) > 1e-9 * mean:
            raise BadInputError(f"fibers.diameter_um ({given_mean:g}) is not the length-weighted mean of the table "
                                f"[fibers.diameters] ({mean:.6g} µm); leave diameter_um out (it is derived) or change "
                                "values_um / weights", file=file, key="fibers.diameter_um")
        f["diameter_um"] = mean
    elif dd["distribution"] == "lognormal":
        m = f["diameter_um"]
        if dd["sd_um"] > 10 * m:
            raise BadInputError(f"sd_um ({dd['sd_um']:g}) must be at most 10 × the mean diameter ({m:g} µm)", file=file,
                                key=f"{key}.sd_um")
        if not lo <= m <= hi:
            raise BadInputError(f"the mean diameter {m:g} µm lies outside [min_um, max_um] = [{lo:g}, {hi:g}] µm",
                                file=file, key=f"{key}.min_um")


def _charge_check(j: dict, file) -> None:
    """A jet whose start carries far more charge per length than the needle's potential can hold is
    refused, unless jet.charge_check = "warn" (the run then warns: :func:`warpfiber.jet.run_jet`)."""
    from ..jet.config import CHARGE_RATIO_LIMIT, charge_problem

    ratio, msg = charge_problem(j["voltage_kV"] * 1e3, j["distance_cm"] * 1e-2, j["nozzle_radius_um"] * 1e-6,
                                j["charge_density_C_L"] * 1e3, j["density_kg_m3"])
    if ratio > CHARGE_RATIO_LIMIT and j["charge_check"] == "error":
        raise BadInputError(msg + f'; or set jet.charge_check = "warn" to run it anyway (refused above '
                            f"{CHARGE_RATIO_LIMIT:g}×; docs/jet.md, 'The charge a jet can carry')", file=file,
                            key="jet.charge_density_C_L")


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def _is_control(c: str) -> bool:
    """Characters a TOML basic string must escape (U+0000-U+001F, U+007F) and the other
    non-printables, escaped too so that the stored scene reads back exactly."""
    return ord(c) < 0x20 or ord(c) == 0x7F or (not c.isprintable() and c != " ")


def to_toml(tables: Mapping[str, Mapping]) -> str:
    """Write a validated scene as TOML (values are bool, int, float, str or lists of numbers).

    Hand-written for this closed set of types so the result writer needs no extra dependency.
    """

    def fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            return repr(v)
        if isinstance(v, str):
            return '"' + "".join(_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if _is_control(c) else c) for c in v) + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        raise TypeError(f"cannot write {v!r} as TOML")

    lines = []
    for t, body in tables.items():
        lines.append(f"[{t}]")
        lines.extend(f"{k} = {fmt(v)}" for k, v in body.items())
        lines.append("")
    return "\n".join(lines)


def parse_set(item: str) -> tuple[str, Any]:
    """``"fibers.diameter_um=2.5"`` -> ("fibers.diameter_um", 2.5). Values are read as TOML;
    a bare word that is not TOML is taken as a string."""
    if "=" not in item:
        raise BadInputError(f'--set expects key.path=value, got "{item}"', key=item)
    path, text = item.split("=", 1)
    path = path.strip()
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()
    return path, value


def unique_keys(pairs, flag: str, hint: str = "give each key once") -> dict[str, Any]:
    """``[(key.path, value), ...]`` as a dict; a key given twice is an error naming ``flag``
    (``--set``, ``--vary``), never a silent last-wins."""
    out: dict[str, Any] = {}
    for path, value in pairs:
        if path in out:
            raise BadInputError(f"given twice as {flag} ({show_value(out[path])} and {show_value(value)}); {hint}",
                                file=flag, key=path)
        out[path] = value
    return out


def parse_sets(items) -> dict[str, Any]:
    """``["key.path=value", ...]`` (``--set``) as ``{key.path: value}`` (:func:`parse_set`), each key once."""
    return unique_keys((parse_set(s) for s in items), "--set")


class Scene:
    """A validated, immutable scene.

    ``scene["fibers"]["diameter_um"]`` or ``scene.get("fibers.diameter_um")``; ``scene.kind``,
    ``scene.seed``, ``scene.name``; ``scene.to_toml()``; ``scene.with_overrides({...})``.
    """

    def __init__(self, tables: dict[str, dict], source: str | None = None, given: dict[str, dict] | None = None):
        self._tables = MappingProxyType(
            {t: MappingProxyType(copy.deepcopy(dict(v))) for t, v in tables.items()})
        self.source = source
        # the tables as written (before defaults), so that overrides are checked exactly as the file is
        self._given = copy.deepcopy(given) if given is not None else {t: dict(v) for t, v in tables.items()}

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, raw: Mapping, source: str | None = None, name_hint: str = "scene") -> "Scene":
        tables = _flatten_tables(raw, source)
        given = copy.deepcopy(tables)
        return cls(_validate(tables, source, name_hint), source, given)

    @classmethod
    def from_toml(cls, text: str, source: str | None = None, name_hint: str = "scene",
                  stored: bool = False) -> "Scene":
        """``stored``: the text is a scene a result or checkpoint holds: [solver] keys of other kinds,
        which versions before per-kind solver tables wrote into every scene, are dropped, not refused; a jet
        stored before the charge check (no ``jet.charge_check``) reads back with "warn": it ran, and its
        result must load even where its charge is beyond the bound."""
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise BadInputError(f"not valid TOML: {e}", file=source) from None
        kind = raw.get("scene", {}).get("kind") if isinstance(raw.get("scene"), dict) else None
        if stored and kind in SOLVER_KEYS and isinstance(raw.get("solver"), dict):
            raw["solver"] = {k: v for k, v in raw["solver"].items() if k in SOLVER_KEYS[kind] or k not in TABLES["solver"]}
        if stored and isinstance(raw.get("jet"), dict):
            raw["jet"].setdefault("charge_check", "warn")
        return cls.from_dict(raw, source, name_hint)

    def with_overrides(self, overrides: Mapping[str, Any] | list[str]) -> "Scene":
        """A new scene with ``{"table.key": value}`` (or ``["table.key=value", ...]``) applied to the
        tables as written and validated exactly as a file holding them would be: a key the scene
        does not use (``fibers.curl.*`` on straight fibres) is the same error as in the file. The one
        exception: setting ``fibers.shape`` away from "curly" drops the base scene's own
        ``[fibers.curl]`` table (unless a ``fibers.curl`` key is set too). A key given twice is an error."""
        if isinstance(overrides, (list, tuple)):
            overrides = parse_sets(overrides)
        raw: dict[str, dict] = copy.deepcopy(self._given)
        for path, value in overrides.items():
            table, _, key = path.rpartition(".")
            if not table or table not in TABLES:
                valid = [f"{t}.{k}" for t in TABLES for k in TABLES[t]]
                raise BadInputError(f'unknown key path "{path}"{_closest(path, valid)}; '
                                    "use table.key, e.g. fibers.diameter_um", file="--set", key=path)
            if key not in TABLES[table]:
                raise BadInputError(f'unknown key "{key}"{_closest(key, TABLES[table])}; keys of [{table}]: '
                                    + ", ".join(TABLES[table]), file="--set", key=path)
            raw.setdefault(table, {})[key] = value
        _inline_diameters(raw, "--set", merge=True)
        if (any(p.startswith("fibers.diameters.") for p in overrides) and "fibers.diameter_um" not in overrides
                and raw.get("fibers.diameters", {}).get("distribution", "lognormal") == "table"):
            raw.get("fibers", {}).pop("diameter_um", None)  # a table's mean is derived from the new table
        sets_curl = any(p.startswith("fibers.curl.") for p in overrides)
        if "fibers.shape" in overrides and overrides["fibers.shape"] != "curly" and not sets_curl:
            raw.pop("fibers.curl", None)
        given = copy.deepcopy(raw)
        return Scene(_validate(raw, "--set", self.name), self.source, given)

    # -- access ---------------------------------------------------------------------------------
    def __getitem__(self, table: str) -> Mapping[str, Any]:
        return self._tables[table]

    def __contains__(self, table: str) -> bool:
        return table in self._tables

    def get(self, path: str, default=None):
        table, _, key = path.rpartition(".")
        return self._tables.get(table, {}).get(key, default)

    @property
    def tables(self) -> Mapping[str, Mapping[str, Any]]:
        return self._tables

    @property
    def kind(self) -> str:
        return self._tables["scene"]["kind"]

    @property
    def seed(self) -> int:
        return self._tables["scene"]["seed"]

    @property
    def name(self) -> str:
        return self._tables["scene"]["name"]

    def to_dict(self) -> dict:
        return {t: dict(v) for t, v in self._tables.items()}

    def to_toml(self) -> str:
        return to_toml(self._tables)

    def __eq__(self, other):
        return isinstance(other, Scene) and self.to_dict() == other.to_dict()

    def __repr__(self):
        return f"Scene(kind={self.kind!r}, name={self.name!r}, seed={self.seed})"


def load_scene(name_or_path: str | os.PathLike) -> Scene:
    """Load and validate a scene from a path or a bundled scene name (``"ps-mat"``)."""
    p = Path(name_or_path)
    if p.exists():  # a folder or a device is refused, not taken for a bundled name
        check_input_file(p, "scene file")
    if not p.is_file():
        bundled = bundled_scenes()
        if str(name_or_path) in bundled:
            p = bundled[str(name_or_path)]
        elif p.suffix == ".toml" or os.sep in str(name_or_path):
            raise BadInputError("no such scene file", file=str(name_or_path))
        else:
            raise BadInputError(
                f"neither a scene file nor a bundled scene{_closest(str(name_or_path), bundled)}; "
                "bundled scenes: " + ", ".join(bundled), file=str(name_or_path))
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise BadInputError(f"cannot read scene file: {e}", file=str(p)) from None
    return Scene.from_toml(text, source=str(p), name_hint=p.stem)
