"""``warpfiber bench``: throughput and speed-against-error figures, measured in one run.

Each case times the engine on a small, fixed problem and compares it with a converged or exact
reference computed in the same run:
- ``mat/crossing``: one fibre dropped across another, symplectic (explicit) and linearly implicit
  Euler at dt_safety 0.5 and 0.25 (the automatic explicit step is 0.5 × the stability bound) vs a
  symplectic dt_safety 0.0625 reference; error = largest bead-position difference of the resting
  fibre / d_f. κ_s 1e16 (both steps contact-bound) and, without --quick, 1e18 (the explicit step
  bound by the bonds). Throughput in bead-steps/s; the wall time is what to compare.
- ``mat/contact-search``: a small mat with the hash grid vs the brute-force oracle; error = largest
  bead-position difference / d_f (0 means identical deposits). Bead-steps/s.
- ``mat/curly``, ``mat/spacers``: a small curly mat (quarter-scale dissertation curl, implicit,
  self-contact through the mobile contact list) and a small mat with spacer spheres, hash grid vs
  brute force (frozen search and mobile list alike); error as for contact-search. Bead-steps/s.
- ``mat/capsule-filter``, ``mat/contact-band``: a curly mat with the contact lists' shortcuts off and on
  (every capsule tested vs the capsules that may touch; a curl's own segments 3–4 bonds along listed vs
  proven out of reach each step); error = largest bead-position difference / d_f (0: the same mat).
- ``mat/in-flight``: the calibrated-stiffness mat (implicit) with 1 and 4 (8, 32) fibres in flight;
  error = |thickness / thickness one at a time − 1| for one seed (the statistics over seeds are
  ``tools/mat_integrators.py --in-flight``). Bead-steps/s.
- ``mat/step-growth``: the same mat, one in flight, at the fixed step and with the step growing
  to 8× while the fibre is slow (``solver.dt_growth``); error = |thickness ratio − 1| for one seed
  (``tools/mat_integrators.py`` variants ``implicit@0.5@0.6@8`` give the statistics). Fibres/s.
- ``mat/default`` (full run only): the mats' default integrator (``auto``, at the calibrated PS
  stiffness the implicit θ-step growing to 8×) against the explicit reference on one small mat;
  error = |caliper thickness ratio − 1| for one seed. Fibres/s.
- ``dust/ballistic``: bricks by exact first contact through the column grid vs the brute-force
  loop; error = largest sphere-position difference / d_p. Bodies/s.
- ``dust/modes``: the same bricks (same seed) time-stepped with RK4 and by
  exact first contact; error = largest displacement of a body between the two deposits / d_p.
- ``export/voxels``, ``export/mesh``: a small mat exported as a raw volume and a binary STL at
  several voxel sizes; error = |voxel solid fraction or enclosed mesh volume / exact − 1| (the
  exact solid volume of the tile). Voxels/s (distance-field nodes per second).
- ``jet/single``: ps-jet at a coarse resolution, RK4 and symplectic Euler at two step safeties;
  error = relative landing-diameter difference to RK4 at dt_safety 0.125. Coulomb pairs/s.
- ``jet/batch``: jets at 10-25 kV integrated in one launch vs the same jets one at a time; error =
  largest relative diameter difference (0: batching does not change a jet). Jets/s.
- ``jet/bending``: ps-cone-jet with viscous bending (100 µm insertion, 1 ms; 2 ms in the full run) at
  dt_safety 0.5 (the default) and 0.25, and without bending at 0.5 (its cost); error = |tip travel / tip
  travel(bending, dt_safety 0.1) − 1|. Coulomb pairs/s.
Quote ratios from one run (same device, same load). ``tools/bench_export.py`` measures export at
full size (1 mm², millions of beads).
"""

from __future__ import annotations

import math
import time

import numpy as np

MAT = """
[scene]
kind = "mat"
seed = 11
[domain]
size_um = [{L}, {L}]
[fibers]
diameter_um = 3.0
basis_weight_gsm = {w}
spring_N_m_kg = {ks}
damping_N_s_m_kg = 1e8
[solver]
dt_safety = {safety}
contact_search = "{search}"
integrator = "{integ}"
dt_growth = {grow}
"""


def _crossing(device, safety, ks, integ="symplectic", grow=1):
    import warpfiber as wf
    from .mat import MatEngine
    from .mat.config import MatConfig

    cfg = MatConfig.from_scene(wf.Scene.from_toml(MAT.format(L=60.0, w=1.0, ks=ks, safety=safety, search="grid",
                                                             integ=integ, grow=grow)))
    eng = MatEngine(cfg, device)
    L = cfg.fiber_length
    u = np.arange(cfg.n_beads) * cfg.bead_spacing
    a = np.c_[30e-6 - L / 2 + u, np.full_like(u, 30e-6), np.zeros_like(u)]
    b = np.c_[np.full_like(u, 30e-6), 30e-6 - L / 2 + u, np.zeros_like(u)]
    eng.deposit_fiber(a)
    t0 = time.perf_counter()
    s0 = eng.solver.steps
    eng.deposit_fiber(b)
    wall = time.perf_counter() - t0
    h = eng.deposit.numpy()
    return h["x"][h["body"] == 1], wall, (eng.solver.steps - s0) * cfg.n_beads, cfg


def _mat(device, search, L, w, in_flight=1, ks=1e13, integ="symplectic", grow=1):
    import warpfiber as wf

    sc = wf.Scene.from_toml(MAT.format(L=L, w=w, ks=ks, safety=0.5, search=search, integ=integ, grow=grow))
    r = wf.run(sc.with_overrides({"solver.fibers_in_flight": in_flight}), device=device)
    s = r.summary
    return r["beads/position_m"], s["engine_s"], s["bead_steps"], s


CURLY = """
[scene]
kind = "mat"
seed = 2
[domain]
size_um = [60.0, 60.0]
[fibers]
diameter_um = 0.8
density_kg_m3 = 1145.0
basis_weight_gsm = {w}
velocity_m_s = 5.0
shape = "curly"
spring_N_m_kg = 5e18
damping_N_s_m_kg = 8e6
[fibers.curl]
R_um = 15.0
r_um = 2.5
a_um = 4.0
[solver]
integrator = "implicit"
contact_search = "{search}"
"""

SPACERS = MAT + """
[spacers]
diameter_um = 12.0
basis_weight_gsm = 1.0
"""


def _oracle_rows(device, dev, case, text, variant, d_f):
    """A scene run with the hash grid and with the brute-force search: two rows, error = largest
    bead-position difference / d_f between the two deposits."""
    import warpfiber as wf

    out = {}
    for search in ("grid", "brute"):
        r = wf.run(wf.Scene.from_toml(text.replace("{search}", search)), device=device)
        out[search] = (r["beads/position_m"], r.summary)
    err = float(np.abs(out["grid"][0] - out["brute"][0]).max() / d_f)
    return [{"case": case, "device": dev, "variant": f"{search}, {variant}", "wall_s": s["engine_s"],
             "throughput": s["bead_steps"] / max(s["engine_s"], 1e-12), "throughput_unit": "bead-steps/s",
             "error": err, "error_metric": "max bead position difference / d_f, grid vs brute force"}
            for search, (_, s) in out.items()]


def _switch_rows(device, dev, case, text, d_f, variants, metric) -> list[dict]:
    """One scene run once per ``(name, apply)`` of ``variants`` (``apply()`` sets a class-level switch
    before the run; the caller restores it): one row each, error = the largest bead-position
    difference from the first variant's deposit / ``d_f`` (m)."""
    import warpfiber as wf

    out, ref = [], None
    for name, apply in variants:
        apply()
        r = wf.run(wf.Scene.from_toml(text), device=device)
        x, s = r["beads/position_m"], r.summary
        ref = x if ref is None else ref
        out.append({"case": case, "device": dev, "variant": name, "wall_s": s["engine_s"],
                    "throughput": s["bead_steps"] / max(s["engine_s"], 1e-12), "throughput_unit": "bead-steps/s",
                    "error": float(np.abs(x - ref).max() / d_f) if x.shape == ref.shape else float("inf"),
                    "error_metric": metric})
    return out


def _curl_solver_rows(case, device, dev, quick, variants, metric) -> list[dict]:
    """Rows ``case`` in fibres/s of the quarter-scale curl run with each of ``variants``, (label, solver lines), the
    error its caliper's change from the first's (``metric``)."""
    import warpfiber as wf

    w = 0.1 if quick else 0.3
    rows, ref = [], None
    for label, lines in variants:
        text = CURLY.replace("{w}", str(w)).replace("{search}", "grid").replace("[solver]\n", f"[solver]\n{lines}")
        s = wf.run(wf.Scene.from_toml(text), device=device).summary
        ref = ref or s
        rows.append(_fibres_row(case, dev, f"{label}, quarter-scale curl, {w:g} g/m², implicit ({s['steps']} steps)",
                                s, ref, metric))
    return rows


def _curly_rest_rows(device, dev, quick) -> list[dict]:
    """The rest threshold of a curl (solver.rest_speed_frac: a fibre freezes once every bead stayed under
    this fraction of the deposition speed for the rest window): fibres/s against the caliper's change from
    1e-3, the general default. pcl-curly-mat takes 3e-3 (measured over seeds: docs/performance.md, "the
    rest threshold of curls"); one seed here, so the error is one sample."""
    return _curl_solver_rows("mat/curly-rest", device, dev, quick,
                             [(f"rest_speed_frac {f:g}", f"rest_speed_frac = {f:g}\n") for f in (1e-3, 3e-3, 1e-2)],
                             "|caliper / caliper at rest_speed_frac 1e-3 − 1| (one seed)")


def _curly_step_rows(device, dev, quick) -> list[dict]:
    """The step of a curl (solver.dt_safety, the contact bound's fraction that every level of the growing step
    scales with) at pcl-curly-mat's rest threshold: fibres/s against the caliper's change from half the default
    step. Over three seeds of a 0.5 g/m² curly mat 0.5 (the default) and 0.6 could not be told from 0.25, while
    0.7-1.0 thinned every mat by 2-5 % (docs/performance.md, "three more levers"); one seed here."""
    return _curl_solver_rows("mat/curly-step", device, dev, quick,
                             [(f"dt_safety {f:g}{' (default)' if f == 0.5 else ''}, rest 3e-3",
                               f"rest_speed_frac = 3e-3\ndt_safety = {f:g}\n") for f in (0.25, 0.5, 1.0)],
                             "|caliper / caliper at dt_safety 0.25 − 1| (one seed)")


def _fibres_row(case, dev, variant, s, ref, metric) -> dict:
    """A bench row in fibres/s for the mat summary ``s``, its error the thickness relative to ``ref``'s
    (a grown or coarser step does more per bead-step, so fibres/s compares such variants fairly)."""
    return {"case": case, "device": dev, "variant": variant, "wall_s": s["engine_s"],
            "throughput": s["n_fibers"] / max(s["engine_s"], 1e-12), "throughput_unit": "fibres/s",
            "error": abs(s["thickness_um"] / ref["thickness_um"] - 1.0), "error_metric": metric}


def _frozen_list_rows(device, dev, text, variant, d_f) -> list[dict]:
    """``mat/frozen-list``: the same mat with the frozen-neighbour list (the default) and with every bead
    walking the hash grid every step: the speed-up, and the largest bead-position difference (0: the
    list gives the walk's contacts in the walk's order, kernels/frozen_list.py)."""
    from .mat import MatEngine

    default = MatEngine.frozen_list_margin

    def margin(m):
        return lambda: setattr(MatEngine, "frozen_list_margin", m)

    try:
        return _switch_rows(device, dev, "mat/frozen-list", text, d_f,
                            [(f"grid walk every step, {variant}", margin(0.0)),
                             (f"frozen-neighbour list (margin {default:g} d_f), {variant}", margin(default))],
                            "max bead position difference / d_f vs the grid walk")
    finally:
        MatEngine.frozen_list_margin = default


def _capsule_filter_rows(device, dev, quick) -> list[dict]:
    """``mat/capsule-filter``: a curly mat (the curl against itself and the deposit: both contact lists
    busy) with every capsule of every listed element tested, and with the lists naming only the capsules
    within contact distance + margin (the default): the speed-up, and the largest bead-position
    difference (0: a left-out test could not have found a contact, kernels/mobile_list.py)."""
    from .mat.solver import FrozenContactList, MobileContactList

    def filters(on):
        def apply():
            FrozenContactList.capsule_filter = MobileContactList.capsule_filter = on
        return apply

    try:
        return _curl_switch_rows(device, dev, quick, "mat/capsule-filter",
                                 [("every capsule of each listed element", filters(False)),
                                  ("capsule-filtered lists", filters(True))],
                                 "max bead position difference / d_f vs every capsule tested")
    finally:
        filters(True)()


def _curl_switch_rows(device, dev, quick, case, switches, metric) -> list[dict]:
    """:func:`_switch_rows` on the bench's quarter-scale implicit curl (0.1 g/m² quick, else 0.3), each
    variant named by its switch."""
    w = 0.1 if quick else 0.3
    what = f"0.8 µm curly, quarter-scale curl, {w:g} g/m², implicit"
    text = CURLY.replace("{w}", str(w)).replace("{search}", "grid")
    return _switch_rows(device, dev, case, text, 0.8e-6, [(f"{name}, {what}", f) for name, f in switches], metric)


def _contact_band_rows(device, dev, quick) -> list[dict]:
    """``mat/contact-band``: a curly mat with the curl's own segments 3–4 bonds along listed in its mobile
    contact list, and left out of it with the contact kernel proving them out of reach at every step (the
    default, ``MobileContactList.band``; a frame where one is not runs again with them listed): the
    speed-up, and the largest bead-position difference (0: a left-out segment could not have touched)."""
    from .mat.solver import MobileContactList

    default = MobileContactList.band

    def band(b):
        return lambda: setattr(MobileContactList, "band", b)

    try:
        return _curl_switch_rows(device, dev, quick, "mat/contact-band",
                                 [("own segments 3–4 bonds along listed", band(0)),
                                  (f"left out, proven out of reach each step (band {default})", band(default))],
                                 "max bead position difference / d_f vs the band listed")
    finally:
        MobileContactList.band = default


def _default_rows(device, dev) -> list[dict]:
    """``mat/default``: the mats' default integrator (``auto``: at the calibrated PS stiffness the
    implicit θ-step, growing to 8×) against the explicit reference on the same small mat and seed:
    what the fast default costs in caliper thickness, and what it saves in time."""
    import warpfiber as wf
    from .mat.calibration import ps_spring_constant

    # the table's κ_s as a number: the finite-size warning is about the calibration's claim, not this
    base = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [40.0, 40.0], "fibers.basis_weight_gsm": 1.0,
                                                   "fibers.spring_N_m_kg": ps_spring_constant(3.0, 1e8)})
    out = []
    ref = None
    for name, integ in (("explicit (the reference)", "symplectic"), ("auto (the default)", "auto")):
        s = wf.run(base.with_overrides({"solver.integrator": integ}), device=device).summary
        ref = ref or s
        out.append({"case": "mat/default", "device": dev, "variant": f"{name}: {s['integrator']} (κ_s {s['spring_N_m_kg']:.2g}, 40 µm, "
                                                                     "1 g/m²)",
                    "wall_s": s["engine_s"], "throughput": s["n_fibers"] / max(s["engine_s"], 1e-12),
                    "throughput_unit": "fibres/s",
                    "error": abs(s["thickness_caliper_um"] / ref["thickness_caliper_um"] - 1.0),
                    "error_metric": "|caliper thickness / explicit's − 1| (one seed)"})
    return out


def _polydisperse_rows(device, dev) -> list[dict]:
    """``mat/polydisperse``: what the slot layout of fibres of different bead counts costs. The same
    60 µm mat monodisperse and as a one-value table (the polydisperse engine; error = its largest bead
    position difference from the monodisperse deposit / d_f, 0 by construction), and a 2 + 4 µm mat
    (bead-steps/s; a different mat, so its last column is its caliper thickness relative to the
    monodisperse one's, not an error)."""
    import warpfiber as wf

    base = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [60.0, 60.0], "fibers.basis_weight_gsm": 1.5})
    out, ref, t_ref = [], None, None
    for name, sets in (("monodisperse 3 µm", {}), ("slot layout, every fibre 3 µm", {"fibers.diameter_um": {"values": [3.0]}}),
                       ("2 + 4 µm half and half by length", {"fibers.diameter_um": {"values": [2.0, 4.0]}})):
        r = wf.run(base.with_overrides(sets), device=device)
        x, s = r["beads/position_m"], r.summary
        ref = ref if ref is not None else x
        t_ref = t_ref or s["thickness_caliper_um"]
        same = s["fiber_diameter_sd_um"] == 0
        out.append({"case": "mat/polydisperse", "device": dev, "variant": f"{name} (60 µm, 1.5 g/m², implicit)",
                    "wall_s": s["engine_s"], "throughput": s["bead_steps"] / max(s["engine_s"], 1e-12),
                    "throughput_unit": "bead-steps/s",
                    "error": float(np.abs(x - ref).max() / 3e-6) if same else abs(s["thickness_caliper_um"] / t_ref - 1),
                    "error_metric": "max bead position difference from the monodisperse deposit / d_f" if same else
                                    "|caliper thickness / the monodisperse mat's − 1| (a different mat, not an error)"})
    return out


def run_bench(device: str = "cpu", quick: bool = True, progress=None) -> list[dict]:
    """Rows of the contract's bench table (see module docstring).

    ``progress(rows, section)``, when given, is called after each section with every row so far, so a
    caller can keep what a long bench measured if it is stopped half-way (the CLI writes it to ``-o``).
    """
    from .device import device_name

    dev = device_name(device)
    sections = [("mat/crossing", _crossing_rows), ("mat/contact-search", _contact_rows),
                # the search oracle on velocity-only friction: with position-level friction the grid's and
                # brute force's summation order (rounding) moved a curl's freeze here (10,080 vs 10,030 steps,
                # 8e-3 d_f; measured 2026-12-22), velocity-only keeps them within 1e-9 d_f
                ("mat/curly", lambda d, n, q: _oracle_rows(d, n, "mat/curly", CURLY.replace("{w}", str(0.1 if q else 0.3))
                                                           .replace("[solver]\n", "[solver]\nposition_friction = false\n"),
                                                           f"0.8 µm curly, quarter-scale curl, {0.1 if q else 0.3:g} "
                                                           "g/m², implicit, velocity-only friction", 0.8e-6)),
                ("mat/capsule-filter", _capsule_filter_rows), ("mat/contact-band", _contact_band_rows),
                ("mat/curly-rest", _curly_rest_rows), ("mat/curly-step", _curly_step_rows),
                ("mat/spacers", _spacer_rows),
                ("mat/polydisperse", lambda d, n, q: _polydisperse_rows(d, n)), ("mat/in-flight", _in_flight_rows)]
    if not quick:
        sections.append(("mat/default", lambda d, n, q: _default_rows(d, n)))
    sections += [("dust/ballistic", _ballistic_rows), ("dust/modes", _dust_mode_rows), ("export", _export_rows),
                 ("jet", _jet_rows), ("jet/coulomb-kernel", _coulomb_kernel_rows), ("flow", _flow_rows)]
    rows = []
    for name, section in sections:
        rows += section(device, dev, quick)
        if progress is not None:
            progress(rows, name)
    return rows


def _crossing_rows(device, dev, quick):
    rows = []
    for ks in (1e16,) if quick else (1e16, 1e18):
        ref, _, _, cfg = _crossing(device, 0.0625, ks)
        for integ, grow in (("symplectic", 1), ("implicit", 1), ("implicit", 8)):
            for safety in (0.5, 0.25):
                x, wall, bead_steps, c = _crossing(device, safety, ks, integ, grow)
                rows.append({"case": "mat/crossing", "device": dev,
                             "variant": f"{'symplectic Euler' if integ == 'symplectic' else f'implicit θ {c.theta:g}'}, "
                                        f"dt_safety {safety}, dt {c.dt:.2g} s" + (f" growing to ×{grow}" if grow > 1
                                                                                 else "") + f" (κ_s {ks:.0e}, κ_d 1e8)",
                             "wall_s": wall, "throughput": bead_steps / wall, "throughput_unit": "bead-steps/s",
                             "error": float(np.abs(x - ref).max() / cfg.diameter),
                             "error_metric": "max bead position difference / d_f vs symplectic dt_safety 0.0625"})
    return rows


def _small_mat(quick):
    """(side µm, basis weight g/m²) of the bench's small mat."""
    return (50.0, 1.5) if quick else (100.0, 4.0)


def _contact_rows(device, dev, quick):
    L, w = _small_mat(quick)
    xb, wall_b, bs_b, _ = _mat(device, "brute", L, w)
    xg, wall_g, bs_g, _ = _mat(device, "grid", L, w)
    rows = []
    for name, x, wall, bs in (("grid", xg, wall_g, bs_g), ("brute", xb, wall_b, bs_b)):
        rows.append({"case": "mat/contact-search", "device": dev, "variant": f"{name} ({L:g} µm, {w:g} g/m²)",
                     "wall_s": wall, "throughput": bs / max(wall, 1e-12),
                     "throughput_unit": "bead-steps/s",
                     "error": float(np.abs(xg - xb).max() / 3e-6),
                     "error_metric": "max bead position difference / d_f, grid vs brute force"})
    return rows


def _spacer_rows(device, dev, quick):
    sp = SPACERS.format(L=60.0, w=2.0, ks=1e13, safety=0.5, search="{search}", integ="symplectic", grow=1)
    what = "3 µm fibres 2 g/m² + 12 µm spacers 1 g/m²"
    return (_oracle_rows(device, dev, "mat/spacers", sp, what, 3e-6)
            + _frozen_list_rows(device, dev, sp.replace("{search}", "grid"), what, 3e-6))


def _in_flight_rows(device, dev, quick):
    # fibres in flight at once (calibrated-like stiff fibres, implicit): one seed, so the error is
    # one sample of a chaotic deposit (tools/mat_integrators.py --in-flight gives the statistics)
    L, w = _small_mat(quick)
    rows, ser = [], None
    for k in (1, 4) if quick else (1, 8, 32):
        _, wall, bs, s = _mat(device, "grid", L, w, in_flight=k, ks=2e19, integ="implicit")
        ser = ser or s
        rows.append({"case": "mat/in-flight", "device": dev, "variant": f"{k} fibre(s) in flight, implicit, κ_s 2e19 "
                                                                      f"({L:g} µm, {w:g} g/m²)",
                     "wall_s": wall, "throughput": bs / max(wall, 1e-12), "throughput_unit": "bead-steps/s",
                     "error": abs(s["thickness_um"] / ser["thickness_um"] - 1.0),
                     "error_metric": "|thickness / thickness of 1 in flight − 1| (one seed)"})
    # the growing step (solver.dt_growth) against the fixed one, one fibre in flight: fibres/s,
    # since a grown step does more per bead-step
    for grow, s in ((1, ser), (8, _mat(device, "grid", L, w, ks=2e19, integ="implicit", grow=8)[3])):
        rows.append(_fibres_row("mat/step-growth", dev,
                                f"implicit, κ_s 2e19, {'fixed dt' if grow == 1 else f'dt growing to ×{grow}'} "
                                f"({L:g} µm, {w:g} g/m²)", s, ser,
                                "|thickness / thickness at the fixed step − 1| (one seed)"))
    return rows


def _ballistic_rows(device, dev, quick):
    from .dust import BallisticDust, DustConfig
    import warpfiber as wf

    side = 150.0 if quick else 300.0
    dust = DustConfig.from_scene(wf.Scene.from_toml(
        f"[scene]\nkind='dust'\nseed=2\n[domain]\nsize_um=[{side}, {side}]\n"
        "[dust]\nshape='brick'\naspect_ratio=2\nmass_diameter_um=6.0\ndensity_kg_m3=1000.0\nbasis_weight_gsm=40.0\n"))
    pos = {}
    for search in ("grid", "brute"):
        eng = BallisticDust(dust, device, search)
        t0 = time.perf_counter()
        eng.run()
        wall = time.perf_counter() - t0
        pos[search] = (eng.x.numpy()[: eng.n], wall, eng.n_bodies)
    err = float(np.abs(pos["grid"][0] - pos["brute"][0]).max() / dust.diameter)
    rows = []
    for search in ("grid", "brute"):
        _, wall, nb = pos[search]
        rows.append({"case": "dust/ballistic", "device": dev, "variant": f"bricks AR 2, {search} column search",
                     "wall_s": wall, "throughput": nb / wall, "throughput_unit": "bodies/s", "error": err,
                     "error_metric": "max sphere position difference / d_p, grid vs brute force"})
    return rows


def _flow_rows(device, dev, quick):
    """Flow across a square array of cylinders at φ ≈ 0.1: the permeability against Sangani & Acrivos
    (1982) at cylinder radii of 4, 8 (and 16) voxels, one placement each (tools/flow_convergence.py
    averages placements)."""
    import math

    import warpfiber as wf
    from .voxels import VoxelImage

    rows = []
    for R in (4.0, 8.0) if quick else (4.0, 8.0, 16.0):
        s = int(round(R * math.sqrt(math.pi / 0.1)))
        phi = math.pi * R * R / s**2
        i = np.arange(s) + 0.5
        Y, Z = np.meshgrid(i, i, indexing="xy")
        solid = (np.hypot(Y - s / 2 - 0.25, Z - s / 2 - 0.1) <= R)[:, :, None]
        exact = s * s * (-0.5 * math.log(phi) - 0.738 + phi - 0.887 * phi**2 + 2.038 * phi**3) / (4 * math.pi)
        out = wf.flow(VoxelImage(solid, 1.0), periodic_z=True, device=device, tol=1e-6)
        rows.append({"case": "flow/cylinders", "device": dev, "variant": f"LBM D3Q19 TRT, R = {R:g} voxels",
                     "wall_s": out["wall_s"], "throughput": out["mlups"] * 1e6, "throughput_unit": "node updates/s",
                     "error": abs(out["permeability_m2"] / exact - 1),
                     "error_metric": "|k / Sangani-Acrivos − 1|, square array across, φ 0.1"})
    return rows


def _jet_rows(device, dev, quick):
    """ps-jet (coarse) spun for a fixed flight time per integrator and step safety against RK4 at a
    quarter of the automatic step (error: the distance the jet's tip has travelled), and a batch of jets
    in one launch against the same jets one at a time. A fixed time, not the landing: the leading bead of a
    whipping jet lands at times that scatter by a few % (docs/jet.md), which would hide the integrator."""
    import warpfiber as wf
    from .jet import JetBatch, JetConfig

    level = {"jet.insert_length_um": 200.0, "jet.max_segment_um": 8000.0} if quick else \
        {"jet.insert_length_um": 100.0, "jet.max_segment_um": 8000.0}
    t_end = 0.5e-3 if quick else 3e-3  # s of flight
    base = wf.load_scene("ps-jet").with_overrides(level)

    def spin(cfgs, stiffness_hold=True):
        """(distance travelled by each jet's tip at t_end (m), NaN for a jet that failed; Coulomb pairs;
        wall s). ``stiffness_hold`` False: the step checked against the stiffness only at each frame's start
        (as before 2026-12-25)."""
        t0 = time.perf_counter()
        b = JetBatch(cfgs, device, fail_fast=False)  # a failed jet is a row that says so, not a lost bench
        b.stiffness_hold = stiffness_hold
        b.run_until(t_end)
        travel = [math.nan if b.logs[j].error else c.distance - float(b.h["x"][j, 0, 2]) for j, c in enumerate(cfgs)]
        return travel, sum(lg.pairs for lg in b.logs), time.perf_counter() - t0, [lg.error for lg in b.logs]

    ref = spin([JetConfig.from_scene(base).with_(dt_safety=0.125)])[0][0]  # (NaN if the reference failed)
    rows = []
    # RK4 at dt_safety 0.5 throws this jet's top back past the nozzle at 0.39 ms (measured): not in the grid
    # the last row: the default without the stiffness check of every step (kernels/jet.py hold_for_stiffness)
    for integ, saf, hold in (("rk4", 0.25, True), ("symplectic", 0.5, True), ("symplectic", 0.25, True),
                             ("symplectic", 0.5, False)):
        (d,), pairs, wall, (why,) = spin([JetConfig.from_scene(base).with_(integrator=integ, dt_safety=saf)], hold)
        rows.append({"case": "jet/single", "device": dev, "variant": f"ps-jet {level['jet.insert_length_um']:g} µm "
                     f"insertion, {integ}, dt_safety {saf}, {t_end * 1e3:g} ms"
                     + ("" if hold else ", stiffness checked only at each frame's start"), "wall_s": wall,
                     "throughput": pairs / wall, "throughput_unit": "Coulomb pairs/s",
                     "error": abs(d / ref - 1),  # NaN where the jet failed (the reason in "failed")
                     "error_metric": f"|tip travel / tip travel(symplectic, dt_safety 0.125) − 1| at {t_end * 1e3:g} ms"}
                    | ({"failed": why} if why else {}))
    # JETSPIN's example 3 to t = 12 ms (issue 24 item 6: JETSPIN v1.21, built and run serially on this project's
    # development machine by tools/jetspin_peer.py, took 125 s on one core; docs/jet.md "JETSPIN run here");
    # error: the first arrival against JETSPIN's 10.33 ms there
    sp = wf.load_scene("jetspin-pvp")
    cfg_sp = JetConfig.from_scene(sp)
    t0 = time.perf_counter()
    b = JetBatch([cfg_sp], device)
    b.run_until(12e-3)
    wall = time.perf_counter() - t0
    first = b.logs[0].first_land
    rows.append({"case": "jet/jetspin-pvp", "device": dev, "variant": "JETSPIN example 3 (jetspin closure) to 12 ms",
                 "wall_s": wall, "throughput": b.logs[0].pairs / wall, "throughput_unit": "Coulomb pairs/s",
                 "error": abs(first["t"] / 10.327e-3 - 1) if first else math.nan,
                 "error_metric": "|first arrival / JETSPIN's 10.33 ms − 1| (JETSPIN v1.21: 125 s on one CPU core)"})
    n_jets = 8 if quick else 64
    # 10-12 kV: at 18.6 kV this coarse jet throws a dry loop above the nozzle at 0.54 ms (measured)
    cfgs = [JetConfig.from_scene(base.with_overrides({"jet.voltage_kV": 10.0 + 2.0 * k / (n_jets - 1)}))
            for k in range(n_jets)]
    together, _, wall_b, _ = spin(cfgs)
    n_one = min(n_jets, 4)
    alone, wall_1 = [], 0.0
    for c in cfgs[:n_one]:
        (d,), _, w, _ = spin([c])
        alone.append(d)
        wall_1 += w
    err = max(abs(a / b - 1) for a, b in zip(alone, together))
    for name, wall, n in (("batch", wall_b, n_jets), ("one at a time", wall_1, n_one)):
        rows.append({"case": "jet/batch", "device": dev, "variant": f"{n} ps-jets 10-12 kV, {name}", "wall_s": wall,
                     "throughput": n / wall, "throughput_unit": "jets/s", "error": err,
                     "error_metric": f"max |tip travel batch / alone − 1| at {t_end * 1e3:g} ms (same jets)"})
    return rows + _bending_rows(device, dev, quick)


def _bending_rows(device, dev, quick):
    """ps-cone-jet with viscous bending through the top's bunching (the start-up column's top, 0.15 ms at 100
    µm insertion: what the geometric bound of the step is for, docs/jet.md): the default step and half of it
    against a fifth, and the same jet without bending for its cost."""
    import warpfiber as wf
    from .jet import JetBatch, JetConfig

    t_end = 1e-3 if quick else 2e-3
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 100.0})

    def spin(bend, saf):
        t0 = time.perf_counter()
        b = JetBatch([JetConfig.from_scene(sc.with_overrides({"jet.viscous_bending": bend,
                                                              "solver.dt_safety": saf}))], device, fail_fast=False)
        b.run_until(t_end)
        lg = b.logs[0]
        travel = math.nan if lg.error else b.cfgs[0].distance - float(b.h["x"][0, 0, 2])
        return travel, lg.pairs, time.perf_counter() - t0, lg.error, lg.steps

    ref = spin(True, 0.1)[0]
    rows = []
    for bend, saf in ((True, 0.5), (True, 0.25), (False, 0.5)):
        d, pairs, wall, why, steps = spin(bend, saf)
        rows.append({"case": "jet/bending", "device": dev,
                     "variant": f"ps-cone-jet 100 µm insertion, {'viscous bending' if bend else 'no bending'}, "
                                f"dt_safety {saf}, {t_end * 1e3:g} ms, {steps} steps",
                     "wall_s": wall, "throughput": pairs / wall, "throughput_unit": "Coulomb pairs/s",
                     "error": abs(d / ref - 1),
                     "error_metric": f"|tip travel / tip travel(bending, dt_safety 0.1) − 1| at {t_end * 1e3:g} ms"}
                    | ({"failed": why} if why else {}))
    return rows


def _coulomb_kernel_rows(device, dev, quick):
    """The jet's force kernel alone on a filled batch (J jets of n beads along jittered columns, no host work
    between launches): Coulomb pairs per second, the figure JETSPIN publishes (~8e9 pairs/s on an A30).
    Error: one jet's accelerations against a NumPy sum of the same forces (the softened Coulomb sum with
    the nozzle charge, in the scene's softening form; the uniform field), tension and surface tension off."""
    import warpfiber as wf
    from .jet import JetBatch, JetConfig
    from .jet.config import EPS0

    on_gpu = str(device).startswith("cuda")
    J, n = (4, 256) if quick else ((256, 1024) if on_gpu else (16, 512))
    cfg = JetConfig.from_scene(wf.load_scene("jetspin-pvp")).with_(surface_tension=0.0, gravity=0.0,
                                                                    air_density=0.0, needle_radius=0.0)
    b = JetBatch([cfg] * J, device, capacity=n, fail_fast=False)
    rng = np.random.default_rng(3)
    h = b.h
    for j in range(J):
        h["x"][j, :n] = np.c_[rng.normal(0, 1e-3, n), rng.normal(0, 1e-3, n), np.linspace(0.01, 0.19, n)]
        h["vol"][j, :n] = h["vol0"][j, :n] = rng.uniform(1e-13, 2e-13, n)
        h["G"][j, :n], h["theta"][j, :n], h["sig"][j, :n] = cfg.modulus, cfg.relaxation_time, 0.0
    b.n[:] = n
    b.upload()
    b.d["dt"].fill_(1e-9)
    b.rate_stage(0.0, "z", "k0")  # compile and warm up outside the timing
    b.wp.synchronize_device(device)
    reps = 3 if quick else 10
    t0 = time.perf_counter()
    for _ in range(reps):
        b.rate_stage(0.0, "z", "k0")
    b.wp.synchronize_device(device)
    wall = time.perf_counter() - t0
    # the reference: jet 0 by NumPy from the same lumped masses, charges and softening radii
    x, q, m = h["x"][0, :n], b.d["q"].numpy()[0, :n], b.d["m"].numpy()[0, :n]
    a = cfg.coulomb_softening * b.d["soft"].numpy()[0, :n]
    q_noz = float(b.d["q_noz"].numpy()[0])
    d = x[:, None, :] - x[None, :, :]
    dn = x - b.nozzle[0]
    if cfg.coulomb_softening_form == "linear":  # JETSPIN's |E| = q / (4π ε₀ (R + s max(a_i, a_k))²)
        r = np.sqrt((d**2).sum(-1))
        np.fill_diagonal(r, np.inf)
        den = (r + np.maximum(a[:, None], a[None, :])) ** 2 * r
        rn = np.sqrt((dn**2).sum(-1))
        den_n = (rn + np.maximum(a, cfg.coulomb_softening * cfg.nozzle_radius)) ** 2 * rn
    else:  # R² + s²(a_i² + a_k²), the nozzle's charge softened by a_i alone
        r2 = (d**2).sum(-1) + a[:, None] ** 2 + a[None, :] ** 2
        np.fill_diagonal(r2, np.inf)
        den = r2**1.5
        den_n = ((dn**2).sum(-1) + a**2) ** 1.5
    e = (q[None, :, None] * d / (4 * math.pi * EPS0 * den[..., None])).sum(1)
    e += q_noz * dn / (4 * math.pi * EPS0 * den_n[:, None])
    e[:, 2] -= cfg.field
    want = q[:, None] * e / m[:, None]
    got = b.d["k0v"].numpy()[0, :n]
    err = float(np.abs(got - want).max() / np.abs(want).max())
    return [{"case": "jet/coulomb-kernel", "device": dev, "variant": f"{J} jets × {n} beads, the force kernel alone",
             "wall_s": wall, "throughput": J * n * n * reps / wall, "throughput_unit": "Coulomb pairs/s",
             "error": err, "error_metric": "max |a − a(NumPy sum)| / max |a(NumPy sum)| (jet 0)"}]


def _dust_mode_rows(device, dev, quick):
    """Dynamic (RK4 time stepping) vs ballistic (exact first contact): same seed, same bodies."""
    import warpfiber as wf

    L = 80.0 if quick else 200.0
    base = wf.Scene.from_toml(
        f"[scene]\nkind='dust'\nseed=2\n[domain]\nsize_um=[{L}, {L}]\n"
        "[dust]\nshape='brick'\naspect_ratio=2\nmass_diameter_um=6.0\ndensity_kg_m3=1000.0\n"
        f"basis_weight_gsm={10.0 if quick else 40.0}\n")
    out = {}
    for mode in ("ballistic", "dynamic"):
        t0 = time.perf_counter()
        res = wf.run(base.with_overrides({"dust.mode": mode}), device=device)
        out[mode] = (res, time.perf_counter() - t0)

    from .dust import spheres_by_body

    dd = spheres_by_body(out["dynamic"][0]) - spheres_by_body(out["ballistic"][0])
    dd[..., :2] -= np.round(dd[..., :2] / (L * 1e-6)) * L * 1e-6
    err = float(np.abs(dd).max() / 6e-6)
    rows = []
    for mode, (res, wall) in out.items():
        s = res.summary
        var = "exact first contact" if mode == "ballistic" else (
            f"RK4 dt {s['dt_max_s']:.2g} s, {s['bodies_in_flight']} in flight")
        rows.append({"case": "dust/modes", "device": dev, "variant": f"{mode}: bricks AR 2, {var}", "wall_s": wall,
                     "throughput": s["n_particles"] / wall, "throughput_unit": "bodies/s", "error": err,
                     "error_metric": "max body displacement / d_p, dynamic vs ballistic (same bodies)"})
    return rows


def _export_rows(device, dev, quick):
    import tempfile
    from pathlib import Path

    import warpfiber as wf

    L = 40.0 if quick else 100.0
    res = wf.run(wf.Scene.from_toml(MAT.format(L=L, w=2.0, ks=1e13, safety=0.5, search="grid", integ="symplectic", grow=1)),
                 device=device)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        wf.export(res, Path(tmp) / "warm.raw", device=device)  # compile the kernels outside the timing
        try:
            import skimage  # noqa: F401  (surface export's marching cubes; the export extra)
            cases = (("raw", "export/voxels", (2, 4, 8)), ("stl", "export/mesh", (4, 8)))
        except ImportError:
            cases = (("raw", "export/voxels", (2, 4, 8)),)
        for fmt, case, k_list in cases:
            for k in k_list:
                t0 = time.perf_counter()
                rep = wf.export(res, Path(tmp) / f"b.{fmt}", voxel_um=3.0 / k, device=device)
                wall = time.perf_counter() - t0
                got = rep["voxel_solid_fraction"] if fmt == "raw" else rep["mesh_volume_um3"] / rep["solid_volume_um3"]
                ref = rep["svf_exact"] if fmt == "raw" else 1.0
                rows.append({"case": case, "device": dev, "variant": f"{fmt}, voxel d_f/{k} ({L:g} µm mat)",
                             "wall_s": wall, "throughput": float(np.prod(rep["voxels"])) / wall,
                             "throughput_unit": "voxels/s", "error": abs(got / ref - 1),
                             "error_metric": "|voxel solid fraction or mesh volume / exact − 1|"})
    return rows


def synthetic_mat(size_um: float, d_um: float, gsm: float, density: float, thickness_um: float, seed: int = 0):
    """A :class:`~warpfiber.Result` of straight fibres across the periodic tile at random in-plane
    angles and uniform random heights in [r, thickness − r], with the bead count and total length of
    a deposit of ``gsm`` g/m² (beads one diameter apart). Not a deposit (fibres overlap): a stand-in
    of the right size for export and analysis benchmarks."""
    import warpfiber as wf
    from .results import Result

    L, d = size_um * 1e-6, d_um * 1e-6
    r = d / 2
    total_len = gsm * 1e-3 * L * L / (density * np.pi * r * r)
    n_f = max(1, int(round(total_len / L)))
    n_b = int(round(L / d)) + 1
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, np.pi, n_f)
    c = rng.uniform(0, L, (n_f, 2))
    z = rng.uniform(r, thickness_um * 1e-6 - r, n_f)
    s = np.linspace(-L / 2, L / 2, n_b)
    x = np.empty((n_f, n_b, 3))
    x[:, :, 0] = c[:, :1] + np.cos(th)[:, None] * s
    x[:, :, 1] = c[:, 1:] + np.sin(th)[:, None] * s
    x[:, :, 2] = z[:, None]
    x = x.reshape(-1, 3)
    arrays = {"beads/position_m": x, "beads/radius_m": np.full(len(x), r),
              "beads/body": np.repeat(np.arange(n_f), n_b), "bodies/kind": np.array([b"fiber"] * n_f, dtype="S8"),
              "fibers/offsets": np.arange(n_f + 1) * n_b, "domain/size_m": np.array([L, L])}
    scene = wf.Scene.from_toml(f'[scene]\nkind = "mat"\n[domain]\nsize_um = [{size_um}, {size_um}]\n'
                               f'[fibers]\ndiameter_um = {d_um}\n')
    return Result({"kind": "mat"}, scene, arrays)


def print_table(rows, out):
    print(f"{'case':<20} {'variant':<52} {'wall_s':>8} {'throughput':>12} {'unit':<14} {'error':>9}", file=out)
    for r in rows:
        print(f"{r['case']:<20} {r['variant'][:52]:<52} {r['wall_s']:8.2f} {r['throughput']:12.4g} "
              f"{r['throughput_unit']:<14} {r['error']:9.2e}", file=out)


def plot_speed_vs_error(rows, path):
    """One panel per case: throughput (log) against error (log), a labelled point per variant;
    needs matplotlib (the ``plot`` extra). Rows with zero error (exact oracles) sit on the floor."""
    from .errors import BadInputError
    from .results import atomic_write_via

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise BadInputError("--plot needs matplotlib: pip install 'warpfiber[plot]'") from None
    cases = list(dict.fromkeys(r["case"] for r in rows))
    ncol = min(3, len(cases))
    nrow = (len(cases) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.8 * ncol, 3.6 * nrow), squeeze=False)
    for ax, case in zip(axes.flat, cases):
        rs = [r for r in rows if r["case"] == case]
        floor = min([r["error"] for r in rs if r["error"] > 0] or [1e-16]) / 10
        for r in rs:
            e = max(r["error"], floor)
            ax.scatter(e, r["throughput"])
            ax.annotate(r["variant"][:28], (e, r["throughput"]), fontsize=6, xytext=(3, 3), textcoords="offset points")
        es = [max(r["error"], floor) for r in rs]
        ax.set_xlim(min(es) / 3, max(es) * 3)  # one error value (exact oracles): still a visible range
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{case} ({rs[0]['device']})", fontsize=8)
        ax.set_xlabel(rs[0]["error_metric"][:60], fontsize=6)
        ax.set_ylabel(rs[0]["throughput_unit"], fontsize=7)
    for ax in list(axes.flat)[len(cases):]:
        ax.axis("off")
    fig.tight_layout()
    atomic_write_via(path, lambda tmp: fig.savefig(tmp, dpi=120, format=str(path).rsplit(".", 1)[-1]))
    plt.close(fig)

