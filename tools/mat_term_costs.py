"""What each term of a mat step costs where it runs: frames of one run take turns between the plain step and
steps that run one term a second time into scratch outputs, so the run is the plain run bit for bit and the
extra time per step of a mode is its term's cost, measured on the states the run really passes through.

    python tools/mat_term_costs.py [--scene pcl-curly-mat] [--set KEY=VALUE ...] [--pre 20] [--fibres 2]
                                   [--device cpu] [--out mat_term_costs.json]

Why interleaved: on a shared machine wall times drift by 10-20 % between runs, more than most changes worth
measuring, and a replay of one term on one frozen state can mislead (2026-12-24: such a replay gave the
curl's contact kernel 40 % cheaper for a change that saved 8-10 % of a real step). Frames taking turns see
the same drift and the same states. Modes (each a second launch of the named part after the plain step):

- ``chain``: the chain term (forces, integration, implicit solve) again; it reads the state, writes the stage.
- ``contact``: the contact kernel again, into scratch; ``contact-no-mobile`` / ``contact-no-frozen`` /
  ``contact-no-band`` / ``contact-bare`` the same without the mobile list, the frozen deposit, the band check,
  or all three: the differences to ``contact`` are those parts' costs (without the frozen deposit its beads are
  skipped; spacer spheres are then found by a loop over all of them, so on a mat of many spacers that row is low); ``contact-walk``: every bead walks the
  frozen deposit's hash grid instead of reading its list (the same contacts), what the list saves.
- ``plain-no-relist``: the plain step with the frozen list built at every frame's start and a bead whose row
  went stale within the frame walking the grid until the next frame, instead of building its row again where
  it is read and the whole list only when the deposit or the chains changed (``FrozenContactList.relist``,
  ``refresh``): what those save.

The plain frame's time includes the host's per-frame work (the lists' rebuilds, readbacks); frames that captured a
graph (each mode's first of each length) are left out. A term's row is a difference of two modes' means: it needs
many frames per mode (a curl gives hundreds; a straight fibre's short frames are dominated by the host's work, and
its rows scatter by more than their size). Prints a table (µs per step) and writes JSON.
"""

import argparse
import hashlib
import json
import sys
import time
import tomllib
import types
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.mat import MatConfig, MatEngine  # noqa: E402

MODES = {
    "plain": None,
    "plain-no-relist": None,
    "chain": None,
    "contact": dict(),
    "contact-no-mobile": dict(mobile=False),
    "contact-no-frozen": dict(frozen=False),
    "contact-no-band": dict(band=False),
    "contact-walk": dict(frozen_list=False),
    "contact-bare": dict(mobile=False, frozen=False, band=False),
}


def deposit_sha1(eng) -> str:
    """sha1 of the frozen deposit's bead positions: the plain run's and the measured run's must agree."""
    return hashlib.sha1(eng.deposit.x.numpy()[:eng.deposit.n].tobytes()).hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="pcl-curly-mat")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override (TOML value)")
    ap.add_argument("--pre", type=int, default=20, help="fibres deposited before the measurement")
    ap.add_argument("--fibres", type=int, default=2, help="fibres deposited while measuring")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="mat_term_costs.json")
    a = ap.parse_args()
    over = {k: tomllib.loads(f"v = {v}")["v"] for k, v in (s.split("=", 1) for s in a.set)}
    eng = MatEngine(MatConfig.from_scene(wf.load_scene(a.scene).with_overrides(over)), a.device)
    import warp as wp
    for _ in range(a.pre):
        eng.deposit_one()
    s = eng.solver
    scratch = types.SimpleNamespace(x=wp.zeros_like(s.state.x), v=wp.zeros_like(s.state.v))
    stats = types.SimpleNamespace(pen=wp.zeros_like(s.stats_pen), err=wp.zeros_like(s.err),
                                  band_hit=wp.zeros_like(s.band_hit))
    names = list(MODES)
    mode = ["plain"]
    plain_step = s.step

    def step():
        plain_step()
        if mode[0] == "chain":
            s.chain_term()
        elif not mode[0].startswith("plain"):
            s.launch_contacts(scratch, stats=stats, **MODES[mode[0]])

    s.step = step
    graphs = {m: {} for m in names}  # each mode its own captured graphs
    plain_replay = s._replay

    captured = [False]

    def replay(n):
        s._graphs = graphs[mode[0]]
        before = set(s._graphs)
        plain_replay(n)
        captured[0] = captured[0] or set(s._graphs) != before  # a capture (and compile): not a step's cost
        graphs[mode[0]] = s._graphs

    s._replay = replay
    spent = {m: [0.0, 0] for m in names}
    skipped = [0]
    plain_advance = s.advance
    turn = [0]

    def advance(n, *args, **kw):
        mode[0] = names[turn[0] % len(names)]
        turn[0] += 1
        captured[0] = False
        if s.frozen_contacts is not None:
            s.frozen_contacts.relist = mode[0] != "plain-no-relist"
        wp.synchronize_device(a.device)
        t0 = time.perf_counter()
        r = plain_advance(n, *args, **kw)
        wp.synchronize_device(a.device)
        if not captured[0]:  # frames that captured a graph are left out of the timing
            spent[mode[0]][0] += time.perf_counter() - t0
            spent[mode[0]][1] += n
        else:
            skipped[0] += 1
        return r

    s.advance = advance
    steps0 = s.steps
    for _ in range(a.fibres):
        eng.deposit_one()
    per = {m: spent[m][0] / max(1, spent[m][1]) * 1e6 for m in names}
    base = per["plain"]
    rows = {"plain frame (incl. host work)": base, "chain term": per["chain"] - base,
            "contact kernel": per["contact"] - base,
            "  of it: mobile list": per["contact"] - per["contact-no-mobile"],
            "  of it: frozen deposit": per["contact"] - per["contact-no-frozen"],
            "  of it: band check": per["contact"] - per["contact-no-band"],
            "  (walking the grid for every bead instead of the frozen list: extra)": per["contact-walk"] - per["contact"],
            "  (frozen list built every frame, stale rows walking: extra)": per["plain-no-relist"] - base,
            "  of it: the rest (substrate, spheres, bead loop)": per["contact-bare"] - base}
    out = {"scene": a.scene, "overrides": over, "device": a.device, "pre": a.pre, "fibres": a.fibres,
           "beads_in_flight": s.model.n, "steps": s.steps - steps0, "frames": turn[0],
           "frames_capturing": skipped[0], "deposit_sha1": deposit_sha1(eng),
           "us_per_step": rows, "raw_us_per_step": per}
    print(f"{a.scene} {over or ''} on {a.device}: {out['steps']} steps, {turn[0]} frames, {s.model.n} mobile beads")
    print(f"{'term':52s} {'us/step':>9s} {'ns/bead':>9s}")
    for k, v in rows.items():
        print(f"{k:52s} {v:9.1f} {v / s.model.n * 1e3:9.1f}")
    Path(a.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
