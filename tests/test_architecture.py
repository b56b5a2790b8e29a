"""The structure docs/architecture.md describes, checked: no import cycles, no test reaching into a
private method, every scene kind registered, every device error bit decoded."""

import ast
from pathlib import Path

import pytest

import warpfiber as wf
from warpfiber.kernels.errors import MEANING, DeviceError, decode
from warpfiber.kinds import SceneKind, kind_of
from warpfiber.scene.schema import KIND_TABLES

ROOT = Path(__file__).resolve().parents[1]


def _modules() -> dict[str, Path]:
    mods = {}
    for base, pkg in ((ROOT / "warpfiber", "warpfiber"), (ROOT / "kernels", "warpfiber.kernels")):
        for p in base.rglob("*.py"):
            rel = p.relative_to(base).with_suffix("")
            parts = [pkg] + list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = p
    return mods


def _top_level_imports(name: str, path: Path, known) -> set[str]:
    """Modules ``name`` imports when it is imported (statements outside functions and classes)."""
    is_pkg = path.name == "__init__.py"
    out = set()

    def visit(nodes):
        for node in nodes:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                continue
            if isinstance(node, ast.Import):
                out.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module
                out.add(mod)
                out.update(f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known)
            for field in ("body", "orelse", "finalbody", "handlers"):
                visit(getattr(node, field, []) or [])

    visit(ast.parse(path.read_text()).body)
    return {m for m in out if m in known and m != name}


def test_no_module_imports_another_in_a_cycle():
    mods = _modules()
    graph = {m: _top_level_imports(m, p, mods) - {"warpfiber"} for m, p in mods.items()}
    state, stack, cycles = {}, [], []

    def dfs(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                dfs(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            dfs(m)
    assert cycles == []


def test_no_test_calls_a_private_method():
    found = []
    for p in sorted((ROOT / "tests").glob("test_*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and not (isinstance(node.value, ast.Name) and node.value.id == "self")):
                found.append(f"{p.name}:{node.lineno} .{node.attr}")
    assert found == []


@pytest.mark.parametrize("kind", sorted(KIND_TABLES))
def test_every_scene_kind_is_registered(kind):
    k = kind_of(kind)
    assert isinstance(k, SceneKind) and k.name == kind and callable(k.run) and callable(k.estimate_bytes)


@pytest.mark.parametrize("name", sorted(wf.bundled_scenes()))
def test_every_bundled_scene_has_a_memory_estimate(name):
    sc = wf.load_scene(name)
    dev, host = kind_of(sc).estimate_bytes(sc)
    assert dev > 0 and host > 0


def test_every_error_bit_is_decoded_and_none_dropped():
    assert set(MEANING) == set(DeviceError)
    word = int(DeviceError.NAN | DeviceError.ESCAPED)
    assert decode(word) == [MEANING[DeviceError.NAN], MEANING[DeviceError.ESCAPED]]
    assert decode(int(DeviceError.NAN), {DeviceError.NAN: "mine"}) == ["mine"]
    assert decode(64) == ["unknown device error bits 0x40"]
    assert decode(0) == []


def test_solver_keys_are_per_kind_and_old_results_still_load(tmp_path):
    """Each kind's [solver] holds only the keys its config reads; a stored scene of an older version
    (every [solver] key in every scene) still loads, its foreign keys dropped."""
    from warpfiber.scene.schema import SOLVER_KEYS

    for name in wf.bundled_scenes():
        sc = wf.load_scene(name)
        assert set(sc["solver"]) == set(SOLVER_KEYS[sc.kind]), name
    old = wf.load_scene("ps-jet").to_toml().replace("[solver]\n", "[solver]\ncheck_every = 200\nbodies_in_flight = 0\n")
    with pytest.raises(wf.BadInputError, match="not of a jet scene"):
        wf.Scene.from_toml(old)
    assert wf.Scene.from_toml(old, stored=True) == wf.load_scene("ps-jet")
