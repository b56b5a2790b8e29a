"""Pictures (issue 26): the top view covers exactly the projected areas, colour-by-fibre gives each
fibre one colour, the top view tiles seamlessly, other views are not empty, bad options exit 2."""

import struct

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.cli import main
from warpfiber.errors import BadInputError
from warpfiber.render import render
from warpfiber.results import Result

from conftest import TINY_MAT, needs_cuda


def synthetic(beads, radius, offsets, kinds, body, L=60.0):
    arrays = {"beads/position_m": np.asarray(beads, float) * 1e-6, "beads/radius_m": np.asarray(radius, float) * 1e-6,
              "beads/body": np.asarray(body, np.int32), "bodies/kind": np.array(kinds, dtype="S8"),
              "fibers/offsets": np.asarray(offsets, np.int64), "domain/size_m": np.array([L, L]) * 1e-6}
    return Result({"kind": "mat", "thickness_um": 10.0}, wf.Scene.from_toml(TINY_MAT), arrays)


def test_top_view_covers_the_projected_areas():
    W, L = 600, 60.0
    px = L / W
    # one straight fibre from x = 10 to 40 µm (r = 2 µm) and one spacer sphere (r = 5 µm) apart from it
    xs = np.linspace(10.0, 40.0, 11)
    beads = [(x, 15.0, 5.0) for x in xs] + [(30.0, 42.0, 6.0)]
    res = synthetic(beads, [2.0] * 11 + [5.0], [0, 11], ["fiber", "spacer"], [0] * 11 + [1])
    img = render(res, view="top", width=W, device="cpu", color_by="kind")
    ids = img.body_ids
    fibre, sphere = (ids == 0).sum() * px**2, (ids == 1).sum() * px**2
    exact_f = 30.0 * 4.0 + np.pi * 2.0**2
    rim_f = (2 * 30.0 + 2 * np.pi * 2.0) * px  # a pixel's rim around the outline
    assert abs(fibre - exact_f) < rim_f
    assert abs(sphere - np.pi * 25.0) < 2 * np.pi * 5.0 * px
    assert (img[..., 3] > 0).sum() == (ids >= 0).sum()  # alpha 0 exactly where nothing is hit
    # a sphere across the periodic edge shows on both sides, its area whole
    res = synthetic([(1.0, 30.0, 5.0)], [4.0], [0], ["spacer"], [0])
    ids = render(res, view="top", width=W, device="cpu").body_ids
    assert abs((ids == 0).sum() * px**2 - np.pi * 16.0) < 2 * np.pi * 4.0 * px
    assert (ids[:, :5] == 0).any() and (ids[:, -5:] == 0).any()


@pytest.fixture(scope="module")
def mat():
    return wf.run(wf.Scene.from_toml(TINY_MAT), device="cpu")


def test_colour_by_fibre_gives_each_fibre_one_colour(mat):
    img = render(mat, view="top", width=256, device="cpu", shading=False)
    ids = img.body_ids
    seen = np.unique(ids[ids >= 0])
    assert len(seen) > 5
    colours = {}
    for b in seen:
        rgb = np.unique(img[ids == b][:, :3], axis=0)
        assert len(rgb) == 1  # one colour per fibre
        colours[int(b)] = tuple(rgb[0])
    assert len(set(colours.values())) == len(colours)  # and no two fibres alike


def test_top_view_tiles_seamlessly(mat):
    L = mat["domain/size_m"][0] * 1e6
    W = 200
    a = render(mat, view="top", width=W, device="cpu")
    x0, y0, z0, x1, y1, z1 = a.info["box_um"]
    b = render(mat, view="top", width=W, device="cpu", box_um=[x0 + L / 2, y0, z0, x1 + L / 2, y1, z1])
    # the window shifted by half a tile is the picture rolled by half its width
    rolled = np.roll(np.asarray(a), -W // 2, axis=1)
    differ = np.any(rolled != np.asarray(b), axis=-1).mean()
    assert differ < 0.003  # float32 rays that graze an edge


def test_oblique_side_and_section_are_not_empty(mat, tmp_path):
    for view in ("oblique", "side", "section"):
        img = mat.render(view=view, width=160, device="cpu", color_by="height")
        assert (img[..., 3] > 0).mean() > 0.02, view
        assert "_repr_png_" in dir(img)  # shows itself in a notebook (IPython's display protocol)
    out = tmp_path / "m.png"
    mat.save(tmp_path / "m.h5")
    assert main(["render", str(tmp_path / "m.h5"), "-o", str(out), "--width", "64", "--height", "48",
                 "--view", "oblique"]) == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", data[16:24]) == (64, 48)
    pytest.importorskip("matplotlib")
    for what in ("summary", "profile", "heightmap"):
        f = tmp_path / f"{what}.png"
        assert main(["plot", str(tmp_path / "m.h5"), "-o", str(f), "--what", what]) == 0
        assert f.read_bytes()[:4] == b"\x89PNG"


def test_bad_render_options_exit_2(mat, tmp_path):
    mat.save(tmp_path / "m.h5")
    src = str(tmp_path / "m.h5")
    for extra in (["--view", "front"], ["--width", "0"], ["--color-by", "rainbow"], ["--box-um", "1,2,3"],
                  ["--view", "section", "--section-um", "1e6"]):
        assert main(["render", src, "-o", str(tmp_path / "x.png"), *extra]) == 2, extra
    assert main(["render", src, "-o", str(tmp_path / "x.jpg")]) == 2
    assert main(["render", str(tmp_path / "missing.h5"), "-o", str(tmp_path / "x.png")]) == 2
    assert main(["plot", src, "-o", str(tmp_path / "x.png"), "--what", "everything"]) == 2
    assert not (tmp_path / "x.png").exists()
    with pytest.raises(BadInputError, match="nothing to render"):
        render(mat, box_um=[0, 0, 500, 10, 10, 600], device="cpu")


@needs_cuda
def test_cpu_and_gpu_pictures_agree(mat):
    a = render(mat, view="top", width=200, device="cpu")
    b = render(mat, view="top", width=200, device="cuda:0")
    assert np.any(np.asarray(a) != np.asarray(b), axis=-1).mean() < 0.002  # a grazing ray may differ


def test_a_jet_path_is_drawn():
    # a helix descending 10 cm: the last snapshot of a jet result
    s = np.linspace(0, 1, 200)
    x = np.stack([0.01 * s * np.cos(20 * s), 0.01 * s * np.sin(20 * s), 0.1 * (1 - s)], 1)
    arrays = {"jet/snapshots/offsets": np.array([0, 200]), "jet/snapshots/position_m": x,
              "jet/snapshots/radius_m": np.full(200, 5e-6), "jet/snapshots/time_s": np.array([1e-3])}
    res = Result({"kind": "jet"}, wf.Scene.from_toml(TINY_MAT), arrays)
    for view in ("side", "top", "oblique"):
        img = render(res, view=view, width=120, device="cpu")
        hit = int((img[..., 3] > 0).sum())
        assert 30 < hit < 0.5 * img.shape[0] * img.shape[1], view  # a line across the picture, not a blot
        assert img.shape[0] <= 3 * img.shape[1]  # framed, not a sliver
