"""The wheel ships every subpackage: a folder of modules missing from pyproject's package list
works from a checkout (tests run there) but is absent after ``pip install .``."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(sys.version_info < (3, 11), reason="tomllib")
def test_every_subpackage_is_listed_in_pyproject():
    import tomllib

    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(conf["packages"])
    found = {"warpfiber." + ".".join(p.parent.relative_to(ROOT / "warpfiber").parts)
             for p in (ROOT / "warpfiber").rglob("*.py") if p.parent != ROOT / "warpfiber"}
    found |= {"warpfiber"} | {f"warpfiber.{k.split('.')[-1]}" for k in conf["package-dir"]}
    assert found - listed == set(), "add these to [tool.setuptools] packages"
    assert set(conf["package-dir"].values()) == {"kernels", "scenes"}
