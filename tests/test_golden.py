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

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import golden  # noqa: E402

RECORD = json.loads(golden.RECORD.read_text())


@pytest.mark.parametrize("name", sorted(golden.CASES))
def test_same_result_as_recorded(name):
    if RECORD["fingerprint"] != golden.fingerprint():
        pytest.skip(f"recorded on {RECORD['fingerprint']}, this is {golden.fingerprint()}: bit-identity is per machine")
    assert golden.differences(RECORD["cases"][name], golden.run_case(name)) == []
