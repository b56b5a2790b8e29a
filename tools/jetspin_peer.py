"""JETSPIN v1.21, the reference code of the Reneker–Yarin jet, run side by side with warpfiber (issue 24 items 2
and 6): build it, write its input for example 3 at another spacing or end time, run it on one core, and read its
log into the numbers tools/jet_jetspin.py reports for warpfiber.

    python tools/jetspin_peer.py [--peer DIR] [--spacings 200 100 50] [--final-ms 32] [--window MS MS]
        [--timing] [--workdir DIR] [-o out.jsonl]

``--peer``: the JETSPIN folder (its ``build.sh`` needs gfortran; default ``../shared/peers/jetspin`` beside the
checkout). ``--timing``: example 3 as shipped, only its end time changed (``--final-ms``, 12 ms as issue 24
timed it), so the wall time is the example's own, output included.

JETSPIN's resolution directive sets the insertion spacing Δ (its start stays the example's 200 µm column, as
tools/jet_jetspin.py keeps it). Its log prints, per print interval (here 0.1 ms), the mean speed ``vc`` and the
volume radius ``rc`` = √(a₀² Δ / l) of the beads removed at the collector in that interval, the mass flux
``mfc`` (added to the print list: the interval means are weighted by it, i.e. by the landed beads, fresh beads
being of equal mass), and the leading bead's axial coordinate ``x`` (the first arrival: when it reaches the
collector, which is earlier than JETSPIN removes it there). Do not copy JETSPIN's code: it is run, and read
only to understand its model (its Coulomb regularisation, docs/jet.md "JETSPIN run here").
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]
DEFAULT_PEER = HERE.parent / "shared" / "peers" / "jetspin"
EXAMPLE = Path("examples") / "input-3" / "input.dat"
PRINT_LIST = "t x vn vc yz n angl lp rc mfc"
WINDOW_MS = (22.0, 32.0)
TIP_MS = (0.1, 0.2, 0.5, 1.0, 2.0, 4.0, 6.0, 8.0)  # times at which the leading bead's travel is reported


class PeerError(RuntimeError):
    """JETSPIN could not be built, run or read (the message says which and why)."""


def build(peer: Path) -> Path:
    """Build JETSPIN with the peer's ``build.sh`` (gfortran) and return the executable's path."""
    script = peer / "build.sh"
    if not script.is_file():
        raise PeerError(f"{script}: not found (pass --peer, the JETSPIN folder with build.sh)")
    p = subprocess.run(["bash", str(script)], capture_output=True, text=True)
    exe = Path(p.stdout.strip().splitlines()[-1]) if p.stdout.strip() else None
    if p.returncode != 0 or exe is None or not exe.is_file():
        raise PeerError(f"{script} failed (rc {p.returncode}; it needs gfortran): {(p.stderr or p.stdout)[-500:]}")
    return exe


def _directive(text: str, key: str, value: str | None) -> str:
    """``text`` (a JETSPIN input) with directive ``key`` set to ``value`` (all of its value words replaced,
    the line's ``!`` comment kept; None: the line removed); a key not present is added before ``Finish``."""
    pat = re.compile(rf"^(\s*){re.escape(key)}\s+(?!maxnumber)[^!\n]*?(\s*!.*)?$", re.M)
    if value is None:
        return pat.sub("", text)
    if pat.search(text):
        return pat.sub(lambda m: f"{m.group(1)}{key} {value}{m.group(2) or ''}", text, count=1)
    return re.sub(r"^(\s*)Finish", rf"\1{key} {value}\n\1Finish", text, count=1, flags=re.M)


def example_input(peer: Path, spacing_um: float | None, final_ms: float, print_ms: float | None = 0.1) -> str:
    """Example 3's input with the end time ``final_ms`` and, unless None, the resolution Δ = ``spacing_um``
    (replacing ``points``: JETSPIN refuses both), the print interval ``print_ms`` (ms), the print list
    :data:`PRINT_LIST`, and jet snapshots (xyz) only at the end."""
    text = (peer / EXAMPLE).read_text()
    text = _directive(text, "final time", f"{final_ms * 1e-3:.6g}")
    if spacing_um is not None:
        text = _directive(text, "points", None)
        text = _directive(text, "resolution", f"{spacing_um * 1e-4:.6g}")  # cm
    if print_ms is not None:
        text = _directive(text, "print time", f"{print_ms * 1e-3:.6g}")
        text = _directive(text, "print list", PRINT_LIST)
        text = _directive(text, "print xyz", f"{final_ms * 1e-3:.6g}")
    return text


def run(exe: Path, workdir: Path, text: str) -> float:
    """Write ``text`` as workdir/input.dat, run JETSPIN there (serial), return the wall time (s)."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "input.dat").write_text(text)
    t0 = time.perf_counter()
    with open(workdir / "log.txt", "w") as log:
        p = subprocess.run([str(exe)], cwd=workdir, stdout=log, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t0
    tail = (workdir / "log.txt").read_text()[-400:]
    if p.returncode != 0 or "ERROR" in tail:
        raise PeerError(f"JETSPIN in {workdir} failed (rc {p.returncode}): {tail.strip()[-300:]}")
    return wall


def parse_log(text: str) -> dict[str, np.ndarray]:
    """The table of a JETSPIN log: column name → values (CGS, as printed). Columns from the header line
    ``#    nstep   t (s)   x (cm) ...``."""
    names, rows = None, []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#") and "nstep" in s:
            names = re.sub(r"\([^)]*\)", " ", s.lstrip("#")).split()  # the names, without their units
        elif names and s and s[0].isdigit():
            vals = s.split()
            if len(vals) == len(names):
                try:
                    rows.append([float(v) for v in vals])
                except ValueError:
                    pass
    if not names or not rows:
        raise PeerError("no table found in the JETSPIN log (is it a finished run's log.txt?)")
    a = np.array(rows)
    return {n: a[:, k] for k, n in enumerate(names)}


def summarize(cols: dict[str, np.ndarray], distance_cm: float, window_ms=WINDOW_MS) -> dict:
    """First arrival (ms): when the leading bead reaches the collector, between the last print before it and
    the first at it, at the speed of the two prints before (JETSPIN holds a bead at the collector until it
    removes it, so the print's ``x`` stops at the distance); the first removal (ms) and the speed of the beads
    removed then (m/s); and the stream's mass-flux-weighted mean speed (m/s) and volume radius (µm) over the
    prints in ``window_ms`` [start, end)."""
    t, x, vc, rc = cols["t"], cols["x"], cols["vc"], cols["rc"]
    out = {"simulated_ms": float(t[-1] * 1e3)}
    at = np.nonzero(x >= distance_cm * (1 - 1e-9))[0]
    if at.size and at[0] >= 2:
        k = at[0]
        speed = (x[k - 1] - x[k - 2]) / (t[k - 1] - t[k - 2])
        out["first_arrival_ms"] = float((t[k - 1] + min(t[k] - t[k - 1], (distance_cm - x[k - 1]) / speed)) * 1e3)
    removed = np.nonzero(vc > 0)[0]
    if removed.size:
        out.update(first_removal_ms=float(t[removed[0]] * 1e3), first_speed_m_s=float(vc[removed[0]] * 1e-2))
    w = cols.get("mfc", np.ones_like(t))
    m = (t * 1e3 >= window_ms[0]) & (t * 1e3 < window_ms[1]) & (vc > 0)
    if m.any():
        out.update(stream_speed_m_s=float(np.average(vc[m], weights=w[m]) * 1e-2),
                   stream_radius_um=float(np.average(rc[m], weights=w[m]) * 1e4), stream_prints=int(m.sum()))
    if "n" in cols:
        out["n_beads_max"] = int(cols["n"].max())
    # the leading bead's distance from the nozzle (cm) at TIP_MS, interpolated between prints (before it lands)
    out["tip_cm"] = {f"{tm:g}": float(np.interp(tm * 1e-3, t, x)) for tm in TIP_MS if tm * 1e-3 <= t[-1]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peer", type=Path, default=DEFAULT_PEER, help="JETSPIN folder (build.sh, examples/)")
    ap.add_argument("--spacings", type=float, nargs="*", default=[200.0, 100.0, 50.0], help="µm")
    ap.add_argument("--final-ms", type=float, default=None, help="end time (default 32 ms; --timing: 12 ms)")
    ap.add_argument("--window", type=float, nargs=2, default=list(WINDOW_MS), help="stream window, ms")
    ap.add_argument("--timing", action="store_true", help="example 3 as shipped, only its end time changed")
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/jetspin-runs"))
    ap.add_argument("-o", "--out")
    a = ap.parse_args(argv)
    try:
        exe = build(a.peer)
        final = a.final_ms if a.final_ms is not None else (12.0 if a.timing else 32.0)
        distance = float(re.search(r"collector distance\s+([\d.eEdD+-]+)",
                                   (a.peer / EXAMPLE).read_text()).group(1).replace("d", "e").replace("D", "e"))
        cases = [None] if a.timing else a.spacings
        for d in cases:
            text = example_input(a.peer, d, final, None if a.timing else 0.1)
            wd = a.workdir / ("timing" if d is None else f"spacing{d:g}")
            wall = run(exe, wd, text)
            row = {"code": "JETSPIN v1.21", "spacing_um": 200.0 if d is None else d, "final_ms": final,
                   "timing": a.timing, "wall_s": round(wall, 2)}
            if not a.timing:
                row.update(summarize(parse_log((wd / "log.txt").read_text()), distance, a.window))
                row["window_ms"] = list(a.window)
            print(json.dumps(row), flush=True)
            if a.out:
                with open(a.out, "a") as fh:
                    fh.write(json.dumps(row) + "\n")
    except PeerError as e:
        print(f"jetspin_peer: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
