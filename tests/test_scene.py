"""Scene validation: good scenes, every kind of bad input, overrides."""

import pytest

import warpfiber as wf
from warpfiber.errors import BadInputError
from warpfiber.scene import Scene, parse_set


def scene(text):
    return Scene.from_toml(text, source="t.toml")


def test_bundled_scenes_validate():
    names = wf.bundled_scenes()
    assert "ps-mat" in names
    for name in names:
        sc = wf.load_scene(name)
        assert sc.name == name


def test_defaults_filled_and_frozen(small_mat_toml):
    sc = scene(small_mat_toml)
    assert sc["fibers"]["velocity_m_s"] == 20.0  # default
    assert sc["solver"]["dt_safety"] == 0.5
    assert "spacers" not in sc and "fibers.curl" not in sc  # only what the scene uses
    with pytest.raises(TypeError):
        sc["fibers"]["diameter_um"] = 5.0


def test_roundtrip_toml(small_mat_toml):
    sc = scene(small_mat_toml)
    again = Scene.from_toml(sc.to_toml())
    assert again == sc


@pytest.mark.parametrize("text, key, needle", [
    ("[scene]\nkind = 'mat'\n[fibers]\ndiamter_um = 3\n", "fibers.diamter_um", 'did you mean "diameter_um"'),
    ("[scene]\nkind = 'mat'\n[fiber]\ndiameter_um = 3\n", "fiber", 'did you mean "fibers"'),
    ("[scene]\nkind = 'mat'\n[fibers]\ndiameter_um = 'thick'\n", "fibers.diameter_um", "a number > 0"),
    ("[scene]\nkind = 'mat'\n[fibers]\ndiameter_um = 0\n", "fibers.diameter_um", "> 0"),
    ("[scene]\nkind = 'mat'\n[fibers]\ndiameter_um = -2\n", "fibers.diameter_um", "> 0"),
    ("[scene]\nkind = 'mat'\n[fibers]\nshape = 'wavy'\n", "fibers.shape", '"straight", "curly"'),
    ("[scene]\nkind = 'carpet'\n", "scene.kind", '"mat", "dust", "jet", "process"'),
    ("[scene]\nseed = 1\n", "scene.kind", "needs [scene] kind"),
    ("[scene]\nkind = 'mat'\n[dust]\nshape = 'brick'\n", "dust", 'a "mat" scene has no table [dust]'),
    ("[scene]\nkind = 'mat'\n[domain]\nsize_um = [100]\n", "domain.size_um", "two numbers"),
    ("[scene]\nkind = 'mat'\n[scene.extra]\nx = 1\n", "scene.extra", "unknown table"),
    ("[scene]\nkind = 'mat'\nseed = 1.5\n", "scene.seed", "an integer"),
    ("[scene]\nkind = 'mat'\n[solver]\ngravity = true\n", "solver.gravity", "keys of [solver]"),
    ("[scene]\nkind = 'mat'\n[domain]\nsize_um = [100, 100]\n[fibers]\nlength_um = 500\n",
     "fibers.length_um", "exceeds the shorter domain side"),
    ("[scene]\nkind = 'dust'\n[dust]\nshape = 'brick'\naspect_ratio = 1\n", "dust.aspect_ratio", "bricks"),
    ("[scene]\nkind = 'mat'\n[domain]\nsize_um = [20, 100]\n", "domain.size_um", "at least 8 fibre diameters"),
])
def test_bad_scenes_name_file_key_and_allowed(text, key, needle):
    with pytest.raises(BadInputError) as e:
        scene(text)
    msg = str(e.value)
    assert e.value.key == key
    assert "t.toml" in msg and f"[{key}]" in msg
    assert needle in msg


def test_malformed_toml():
    with pytest.raises(BadInputError, match="not valid TOML"):
        scene("[scene\nkind = 'mat'")


def test_missing_file_and_unknown_bundled():
    with pytest.raises(BadInputError, match="no such scene file"):
        wf.load_scene("nope/missing.toml")
    with pytest.raises(BadInputError, match='did you mean "ps-mat"'):
        wf.load_scene("ps-mta")


def test_overrides_validate_like_the_file(small_mat_toml):
    sc = scene(small_mat_toml)
    sc2 = sc.with_overrides(["fibers.diameter_um=2.5", "domain.size_um=[80, 70]", "fibers.shape=straight"])
    assert sc2["fibers"]["diameter_um"] == 2.5 and sc2["domain"]["size_um"] == [80.0, 70.0]
    assert sc["fibers"]["diameter_um"] == 3.0  # original untouched
    with pytest.raises(BadInputError, match='did you mean "diameter_um"'):
        sc.with_overrides(["fibers.diametr_um=2"])
    with pytest.raises(BadInputError, match="unknown key path"):
        sc.with_overrides(["fibres.diameter_um=2"])
    with pytest.raises(BadInputError, match="> 0"):
        sc.with_overrides({"fibers.velocity_m_s": 0})
    with pytest.raises(BadInputError, match="has no table"):
        sc.with_overrides({"dust.shape": "brick"})
    curly = sc.with_overrides({"fibers.shape": "curly"})
    assert curly["fibers.curl"]["R_um"] == 60.0  # dissertation defaults arrive with the shape


def test_parse_set_values():
    assert parse_set("a.b=3") == ("a.b", 3)
    assert parse_set("a.b=[1, 2]") == ("a.b", [1, 2])
    assert parse_set("a.b=brick") == ("a.b", "brick")  # bare word -> string
    assert parse_set('a.b="brick"') == ("a.b", "brick")
    with pytest.raises(BadInputError):
        parse_set("novalue")


def test_calibrated_spring_outside_range_is_bad_input(small_mat_toml):
    from warpfiber.mat.config import MatConfig

    sc = scene(small_mat_toml).with_overrides({"fibers.spring_N_m_kg": "calibrated",
                                               "fibers.diameter_um": 0.5})
    with pytest.raises(BadInputError, match="spring_N_m_kg"):
        MatConfig.from_scene(sc)
