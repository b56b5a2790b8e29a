"""Every bundled scene, and each code path a refactor touches, gives the result recorded in
tests/data/golden_cpu.json bit for bit (summary keys and a hash of every array; tools/golden.py).

Bit-identity holds on one machine: Warp compiles CPU kernels for the host's instruction set, so on
a machine whose fingerprint (CPU, Python, Warp, NumPy) differs from the record's the comparison is
skipped with the reason; rerun ``python tools/golden.py --write`` on the code before a change to
make it hold there.
"""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import golden  # noqa: E402

RECORD = json.loads(golden.RECORD.read_text())


@pytest.mark.parametrize("name", sorted(golden.CASES))
def test_same_result_as_recorded(name):
    if RECORD["fingerprint"] != golden.fingerprint():
        pytest.skip(f"recorded on {RECORD['fingerprint']}, this is {golden.fingerprint()}: bit-identity is per machine")
    assert golden.differences(RECORD["cases"][name], golden.run_case(name)) == []


def test_mat_term_costs_leaves_the_run_unchanged(tmp_path):
    """tools/mat_term_costs.py runs terms a second time into scratch on interleaved frames: the run it measures
    must be the plain run bit for bit (a small curl: the mobile list, the frozen list and the band all in use; and
    frames without the frozen list's relist, whose stale rows walk the grid instead, take turns with frames with it)."""
    import subprocess

    import warpfiber as wf
    from mat_term_costs import deposit_sha1
    from warpfiber.mat import MatConfig, MatEngine

    over = {"fibers.length_um": 150.0, "fibers.basis_weight_gsm": 0.05}
    out = tmp_path / "tc.json"
    subprocess.run([sys.executable, str(ROOT / "tools" / "mat_term_costs.py"), "--pre", "1", "--fibres", "2",
                    "--set", "fibers.length_um=150.0", "--set", "fibers.basis_weight_gsm=0.05", "--out", str(out)],
                   check=True, capture_output=True)
    got = json.loads(out.read_text())
    eng = MatEngine(MatConfig.from_scene(wf.load_scene("pcl-curly-mat").with_overrides(over)), "cpu")
    eng.deposit_one()
    s0 = eng.solver.steps
    for _ in range(2):
        eng.deposit_one()
    assert got["steps"] == eng.solver.steps - s0 and got["frames"] >= 7
    assert got["deposit_sha1"] == deposit_sha1(eng)
    # (the times themselves are not asserted: on a busy machine a small case's difference can be negative)
    assert set(got["raw_us_per_step"]) == {"plain", "plain-no-relist", "chain", "contact", "contact-no-mobile",
                                           "contact-no-frozen", "contact-no-band", "contact-walk", "contact-bare"}
