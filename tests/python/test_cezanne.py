"""The Python module against the command line: the same scene gives the same
channels, errors, check and compare dicts; keys changed from Python change the
picture; channels are views of the render, and the GIL is free while it runs."""

import json
import os
import subprocess
import threading
import time

import numpy as np
import pytest

import cezanne

SRC = os.environ.get("CZ_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
CLI = os.environ.get("CZ_BINARY", os.path.join(SRC, "build", "cezanne"))
VALIDATION = os.path.join(SRC, "scenes", "validation")
SPHERICAL = os.path.join(VALIDATION, "spherical.toml")

# Every channel the EXR holds, by the Render's attribute of it.
CHANNELS = ["R", "G", "B", "A", "Z", "objectId", "instanceId", "projectionId", "residual",
            "flags"]


def cli(*args, check=True):
    return subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, check=check)


def assert_same_channels(render, exr_path, channels=CHANNELS):
    ref = cezanne.read(exr_path)
    assert (render.width, render.height) == (ref.width, ref.height)
    for name in channels:
        a, b = getattr(render, name), getattr(ref, name)
        assert a.dtype == np.float32
        assert np.array_equal(a, b), f"channel {name} differs"
    for name in ["P", "N"]:
        assert np.array_equal(getattr(render, name), getattr(ref, name)), name


def test_render_arrays_equal_cli_exr(tmp_path):
    out = tmp_path / "cli.exr"
    cli("render", SPHERICAL, "-o", out, "--quiet", "--threads", 2)
    r = cezanne.load(SPHERICAL).render(threads=1)
    assert_same_channels(r, out)
    assert not np.isnan(r.rgba).any() and not np.isnan(r.Z).any()
    assert r.stats["hits"] == int((r.objectId >= 0).sum())
    assert r.stats["residual_max"] <= 0.05


def test_render_overrides_and_write_match_cli(tmp_path):
    out = tmp_path / "cli.exr"
    cli("render", SPHERICAL, "-o", out, "--quiet", "--width", 64, "--height", 48, "--spp", 2,
        "--tol", 0.02, "--seed", 7)
    r = cezanne.load(SPHERICAL).render(width=64, height=48, spp=2, tol=0.02, seed=7)
    assert (r.width, r.height, r.stats["spp"], r.stats["seed"]) == (64, 48, 2, 7)
    assert_same_channels(r, out)
    mine = tmp_path / "py.exr"
    r.write(mine)
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    assert_same_channels(cezanne.read(mine), out)


def test_raster_arrays_equal_cli_exr(tmp_path):
    out = tmp_path / "raster.exr"
    cli("raster", SPHERICAL, "-o", out, "--quiet")
    r = cezanne.load(SPHERICAL).raster()
    assert not r.has_residual
    assert_same_channels(r, out, [c for c in CHANNELS if c != "residual"])


def test_scene_error_is_the_cli_line(tmp_path):
    text = open(SPHERICAL).read().replace("fov = 45", "fov = 200")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    res = cli("render", bad, "-o", tmp_path / "x.exr", "--quiet", check=False)
    assert res.returncode == 2
    line = res.stderr.strip()
    assert line.startswith("cezanne: error: ")
    with pytest.raises(cezanne.SceneError) as e:
        cezanne.load(bad)
    assert "cezanne: error: " + str(e.value) == line
    assert isinstance(e.value, ValueError)

    missing = tmp_path / "missing.toml"
    res = cli("check", missing, check=False)
    with pytest.raises(cezanne.SceneError) as e:
        cezanne.load(missing)
    assert "cezanne: error: " + str(e.value) == res.stderr.strip()


def test_bad_dict_raises_scene_error_naming_the_key():
    data = cezanne.load(SPHERICAL).data
    data["camera"]["fov"] = -3
    with pytest.raises(cezanne.SceneError, match="fov"):
        cezanne.Scene.from_dict(data)
    scene = cezanne.load(SPHERICAL)
    scene["image"]["spp"] = "four"
    with pytest.raises(cezanne.SceneError, match="spp"):
        scene.render()
    with pytest.raises(cezanne.SceneError):
        cezanne.load(SPHERICAL).render(tol=0)


def test_check_dict_equals_check_json():
    ref = json.loads(cli("check", SPHERICAL, "--json").stdout)
    assert cezanne.load(SPHERICAL).check() == ref
    ref = json.loads(cli("check", SPHERICAL, "--json", "--width", 50, "--height", 40).stdout)
    assert cezanne.load(SPHERICAL).check(width=50, height=40) == ref


def test_changing_n_changes_the_picture(tmp_path):
    scene = cezanne.load(SPHERICAL)
    before = scene.render()
    scene["projection"][0]["n"] = [-1, -1, 0, 0]
    after = scene.render()
    changed = np.mean(np.any(before.rgb != after.rgb, axis=2))
    assert changed > 0.2
    assert scene.check()["projections"][0]["n"] == [-1, -1, 0, 0]
    assert not scene.check()["projections"][0]["straight_rays"]
    # The same as the command line on the scene as TOML.
    path = tmp_path / "changed.toml"
    path.write_text(scene.to_toml())
    out = tmp_path / "changed.exr"
    cli("render", path, "-o", out, "--quiet")
    assert_same_channels(after, out)
    # set() by the projection's name does the same.
    again = cezanne.load(SPHERICAL)
    again.set("projection.spherical.n", [-1, -1, 0, 0])
    assert again.get("projection.0.n") == [-1, -1, 0, 0]
    assert np.array_equal(again.render().rgb, after.rgb)


def test_from_dict_renders_as_the_file():
    loaded = cezanne.load(SPHERICAL)
    scene = cezanne.Scene.from_dict(loaded.data, base_dir=VALIDATION)
    a, b = loaded.render(), scene.render()
    assert np.array_equal(a.rgba, b.rgba) and np.array_equal(a.Z, b.Z)
    assert np.array_equal(a.objectId, b.objectId)


def test_compare_dict_equals_compare_json(tmp_path):
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    cli("render", SPHERICAL, "-o", a, "--quiet")
    cli("raster", SPHERICAL, "-o", b, "--quiet")
    ref = json.loads(cli("compare", a, b, "--json").stdout)
    assert cezanne.compare(a, b) == ref
    scene = cezanne.load(SPHERICAL)
    assert cezanne.compare(scene.render(), scene.raster())["id_mismatch"] == ref["id_mismatch"]


def test_paint_equals_cli_paint(tmp_path):
    src = tmp_path / "r.exr"
    cli("render", SPHERICAL, "-o", src, "--quiet")
    cli("paint", src, "-o", tmp_path / "p.png", "--style", "pointillist", "--seed", 3, "--quiet")
    painted = cezanne.paint(src, style="pointillist", seed=3)
    ref = cezanne.read(tmp_path / "p.exr")
    assert np.array_equal(painted.rgba, ref.rgba)
    again = cezanne.paint(cezanne.read(src), style="pointillist", seed=3)
    assert np.array_equal(again.rgba, ref.rgba)
    assert sum(painted.stats["strokes_per_layer"]) > 0
    with pytest.raises(cezanne.SceneError, match="style"):
        cezanne.paint(src, style="cubist")


def test_channels_are_views_of_one_buffer():
    r = cezanne.load(SPHERICAL).render()
    R, rgba, Z = r.R, r.rgba, r.Z
    assert not R.flags.owndata and np.shares_memory(R, rgba)
    # One interleaved buffer of 16 floats a pixel: Z four floats after R.
    addr = lambda a: a.__array_interface__["data"][0]
    assert addr(Z) - addr(R) == 16 and R.strides == (96 * 64, 64) and Z.strides == R.strides
    rgba[0, 0, 0] = 0.25
    assert r.R[0, 0] == 0.25
    assert R.shape == (72, 96) and rgba.shape == (72, 96, 4) and r.P.shape == (72, 96, 3)
    del r  # the arrays keep the render alive
    assert np.isfinite(rgba).all() and rgba[..., 3].max() == 1.0


def test_gil_released_while_rendering():
    scene = cezanne.load(SPHERICAL)
    span = {}

    def work():
        span["begin"] = time.perf_counter()
        scene.render(width=256, height=192, spp=4, threads=1)
        span["end"] = time.perf_counter()

    t = threading.Thread(target=work)
    stamps = []
    t.start()
    while t.is_alive():
        stamps.append(time.perf_counter())
    t.join()
    begin, end = span["begin"], span["end"]
    inside = [begin] + [s for s in stamps if begin < s < end] + [end]
    # This loop runs during the render only if the render lets go of the GIL.
    assert np.diff(inside).max() < 0.5 * (end - begin), (np.diff(inside).max(), end - begin)


def test_stmap_equals_cli_maps(tmp_path):
    out = tmp_path / "map.exr"
    cli("stmap", SPHERICAL, "-o", out, "--overscan", 1.5, "--quiet")
    m = cezanne.load(SPHERICAL).stmap(overscan=1.5)
    assert (m["plate"]["width"], m["plate"]["height"]) == (144, 108)
    for got, path in [(m["map"], out), (m["inverse"], tmp_path / "map.inverse.exr")]:
        ref = cezanne.read(path)
        for name in ["R", "G", "B", "A"]:
            assert np.array_equal(getattr(got, name), getattr(ref, name)), name
    ortho = os.path.join(VALIDATION, "orthographic.toml")
    res = cli("stmap", ortho, "-o", tmp_path / "o.exr", check=False)
    assert res.returncode == 2
    with pytest.raises(cezanne.SceneError) as e:
        cezanne.load(ortho).stmap()
    assert "cezanne: error: " + str(e.value) == res.stderr.strip()
