"""isospline.render / Renderer / write_image / first_hits against the command line."""
import json
import os
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import isospline
from conftest import sphere_volume

oiio = pytest.importorskip("OpenImageIO")

SPHERES = {
    "volume": {"generator": "sphere", "size": 40, "radius": 0.6},
    "surfaces": [{"iso": 0.0, "color": [0.9, 0.5, 0.3], "opacity": 0.5}, {"iso": 0.25}],
    "camera": {"type": "perspective", "eye": [0.4, -3.5, 1.2], "look_at": [0, 0, 0], "fov": 40},
    "lights": [{"type": "headlight"}, {"type": "directional", "direction": [-1, 1, -1], "intensity": 0.5}],
    "shadows": True,
    "image": {"width": 80, "height": 64},
}


def read_image(path, pixel_type="float"):
    inp = oiio.ImageInput.open(str(path))
    assert inp, oiio.geterror()
    pixels = inp.read_image(format=pixel_type)
    names = list(inp.spec().channelnames)
    inp.close()
    return pixels, names


def srgb8(rgba):
    """film.cpp's 8-bit encoding: lround(255 * sRGB(clamp(linear)))."""
    c = np.clip(rgba[..., :3].astype(np.float64), 0, 1)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return np.floor(255 * s + 0.5).astype(np.uint8)


def cli_render(exe, tmp_path, scene, output, *args):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    subprocess.run([str(exe), "render", str(path), "-o", str(output), "--quiet", *args], check=True)


@pytest.mark.parametrize("scene, args, overrides", [
    (SPHERES, [], {}),
    ({"volume": {"generator": "marschner-lobb", "size": 40}, "surfaces": [{"iso": 0.5}],
      "image": {"width": 72, "height": 72}, "normals": "icd"},
     ["--iso", "0.45", "--spp", "2"], {"iso": 0.45, "samples_per_pixel": 2}),
])
def test_render_matches_the_command_line(exe, tmp_path, scene, args, overrides):
    ours = isospline.render(scene, **overrides)
    cli_render(exe, tmp_path, scene, tmp_path / "cli.png", *args)
    cli_render(exe, tmp_path, scene, tmp_path / "cli.exr", *args)
    png, _ = read_image(tmp_path / "cli.png", "uint8")
    assert png.shape == ours["rgba"].shape[:2] + (3,)
    # Byte-identical after the same 8-bit encoding ...
    np.testing.assert_array_equal(srgb8(ours["rgba"]), png)
    # ... and through write_image itself.
    isospline.write_image(ours, tmp_path / "py.png")
    np.testing.assert_array_equal(read_image(tmp_path / "py.png", "uint8")[0], png)
    # The EXR holds the same floats, AOVs included.
    exr, names = read_image(tmp_path / "cli.exr")
    np.testing.assert_array_equal(exr[..., :4], ours["rgba"])
    np.testing.assert_array_equal(exr[..., names.index("depth")], ours["depth"])
    np.testing.assert_array_equal(exr[..., [names.index(f"normal.{a}") for a in "xyz"]], ours["normal"])
    np.testing.assert_array_equal(exr[..., [names.index(f"cell.{a}") for a in "ijk"]], ours["cell"])


def test_render_real_ct_matches_the_command_line(exe, tmp_path, head_path):
    scene = {"volume": {"path": str(head_path)},
             "surfaces": [{"iso": 500, "color": [0.95, 0.75, 0.62], "opacity": 0.35}, {"iso": 1150}],
             "camera": {"type": "auto", "azimuth": 200, "elevation": 10}, "image": {"width": 64, "height": 64}}
    cli_render(exe, tmp_path, scene, tmp_path / "cli.png")
    ours = isospline.render(scene)
    np.testing.assert_array_equal(srgb8(ours["rgba"]), read_image(tmp_path / "cli.png", "uint8")[0])
    # The same volume handed over as a numpy array renders the same.
    v = isospline.load(head_path)
    again = isospline.render(scene, volume=isospline.Volume(v.array.copy(), v.spacing, v.origin, v.direction))
    np.testing.assert_array_equal(again["rgba"], ours["rgba"])


def test_result_layout_and_stats():
    r = isospline.render(SPHERES)
    assert r["rgba"].shape == (64, 80, 4) and r["rgba"].dtype == np.float32
    assert r["depth"].shape == (64, 80) and r["depth"].dtype == np.float32
    assert r["normal"].shape == r["position"].shape == (64, 80, 3)
    assert r["cell"].shape == (64, 80, 3) and r["cell"].dtype == np.int32
    miss = ~np.isfinite(r["depth"])
    assert miss.any() and (~miss).any()
    assert (r["cell"][miss] == -1).all()
    assert (r["rgba"][miss][:, 3] == 0).all()
    assert r["stats"]["width"] == 80 and r["stats"]["rays"] > 0


def test_stats_have_the_command_lines_keys(exe, tmp_path):
    import json
    import subprocess
    stats = tmp_path / "stats.json"
    subprocess.run([str(exe), "render", "--size", "16x16", "-q", "-o", str(tmp_path / "x.png"),
                    "--stats", str(stats)], check=True, capture_output=True)
    cli = set(json.loads(stats.read_text()))
    # total_s and write_s time the command's own file writing, which render() does not do.
    assert cli - {"total_s", "write_s"} <= set(isospline.render(width=16, height=16)["stats"])


def test_first_hits_agree_with_the_depth_aov():
    scene = dict(SPHERES, surfaces=[{"iso": 0.1}], shadows=False)
    r = isospline.render(scene)
    hit = np.isfinite(r["depth"])
    eye = np.array(scene["camera"]["eye"], dtype=float)
    targets = r["position"][hit].astype(np.float64)
    field = isospline.Field(isospline.Renderer(scene).volume)
    hits = isospline.first_hits(field, eye, targets - eye, 0.1)
    assert hits["hit"].all()
    np.testing.assert_allclose(hits["t"], r["depth"][hit], rtol=2e-6)
    np.testing.assert_allclose(hits["normal"], r["normal"][hit], atol=2e-5)
    assert np.mean((hits["cell"] == r["cell"][hit]).all(axis=1)) > 0.99
    np.testing.assert_allclose(hits["position"], targets, atol=2e-5)
    # The exact surface: the field is iso at the hits.
    np.testing.assert_allclose(field.value(hits["position"]), 0.1, atol=1e-5)
    # Misses: rays leaving the volume.
    away = isospline.first_hits(field, eye, [[0, -1, 0], [0, 0, 1]], 0.1)
    assert not away["hit"].any() and np.isinf(away["t"]).all() and (away["cell"] == -1).all()


def test_first_hits_on_a_renderer_and_several_isovalues():
    renderer = isospline.Renderer(SPHERES)
    h = isospline.first_hits(renderer, [0, -3, 0], [[0, 1, 0]], [0.0, 0.25])
    # The outer sphere (iso 0, radius 0.6) comes first along the ray.
    assert h["surface"][0] == 0
    assert h["t"][0] == pytest.approx(3 - 0.6, abs=2e-3)
    with pytest.raises(ValueError, match="zero or non-finite direction"):
        isospline.first_hits(renderer, [0, -3, 0], [[0, 0, 0]], 0.0)


def test_renderer_reuses_its_field_and_matches_render():
    renderer = isospline.Renderer(SPHERES)
    first = renderer.render()
    np.testing.assert_array_equal(first["rgba"], isospline.render(SPHERES)["rgba"])
    other = renderer.render(iso=[0.1], camera={"eye": [3, 0, 0]})
    expected = isospline.render(SPHERES, iso=[0.1], camera={"eye": [3, 0, 0]})
    np.testing.assert_array_equal(other["rgba"], expected["rgba"])
    assert renderer.scene["surfaces"][0]["iso"] == 0.1  # scene overrides stay
    small = renderer.render(width=20, height=10)  # frame sizes do not
    assert small["rgba"].shape == (10, 20, 4) and renderer.scene["image"]["width"] == 80
    renderer.update(background=[1, 0, 0])
    assert renderer.render(width=8, height=8)["rgba"][0, 0, 0] == 1.0


def test_render_with_a_numpy_volume():
    r = isospline.render({"surfaces": [{"iso": 0.0}], "image": {"width": 32, "height": 32}}, volume=sphere_volume())
    assert np.isfinite(r["depth"]).sum() > 50


def test_progress_callback_and_its_exceptions():
    calls = []
    isospline.render(SPHERES, progress=lambda done, total: calls.append((done, total)))
    assert calls and calls[-1][0] == calls[-1][1] == 20  # 80x64 pixels: 5x4 tiles of 16x16

    def fail(done, total):
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        isospline.render(SPHERES, image={"width": 1024, "height": 1024}, progress=fail)


def test_keyboard_interrupt_cancels_a_render():
    # In a child process: a SIGINT that came too late would interrupt pytest itself.
    code = textwrap.dedent("""
        import os, signal, threading, time, isospline
        threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        start = time.time()
        try:
            isospline.render(width=2048, height=2048, samples_per_pixel=16)
            print("finished")
        except KeyboardInterrupt:
            print("interrupted %.2f" % (time.time() - start))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=os.environ)
    assert out.stdout.startswith("interrupted"), out.stdout + out.stderr
    assert float(out.stdout.split()[1]) < 10


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(image={"width": 0}), ValueError, "scene: /image/width: must be a positive integer"),
    (dict(width=0), ValueError, "scene: /image/width"),
    (dict(colour=1), ValueError, "scene: /colour: unknown key"),
    (dict(normals="sobel"), ValueError, "scene: /normals"),
    (dict(iso=[]), ValueError, "iso: needs at least one isovalue"),
    (dict(threads=-1), ValueError, "threads: must be 0"),
    (dict(volume="/no/such/volume.nrrd"), FileNotFoundError, "no such file"),
    (dict(scene="/no/such/scene.json"), FileNotFoundError, "cannot open scene file"),
    (dict(scene={"surfaces": [{"iso": 1}]}), ValueError, "scene: /volume: missing required key"),
])
def test_render_errors(kwargs, error, message):
    with pytest.raises(error, match=message):
        isospline.render(**kwargs)


def test_write_image(tmp_path):
    r = isospline.render(SPHERES, width=32, height=16)
    isospline.write_image(r, tmp_path / "sub" / "out.exr", aovs=["depth"])
    pixels, names = read_image(tmp_path / "sub" / "out.exr")
    assert names == ["R", "G", "B", "A", "depth"]
    np.testing.assert_array_equal(pixels[..., 4], r["depth"])
    isospline.write_image(r["rgba"], tmp_path / "rgba.png")
    with pytest.raises(ValueError, match="unknown image extension"):
        isospline.write_image(r, tmp_path / "out.bmp")
    with pytest.raises(ValueError, match="AOVs need an .exr output"):
        isospline.write_image(r, tmp_path / "out.png", aovs=["depth"])
    with pytest.raises(ValueError, match=r"shape \(H, W, 4\)"):
        isospline.write_image(np.zeros((4, 4, 3)), tmp_path / "x.png")
    (tmp_path / "file").write_text("")
    with pytest.raises(OSError):
        isospline.write_image(r, tmp_path / "file" / "out.png")


def test_two_threads_render_at_once():
    """The GIL is released: two renders in two threads overlap, and on 2 cores they take clearly
    less wall time than one after the other."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("needs 2 cores")
    # One TBB thread per render, so any overlap comes from the two Python threads alone.
    renderer = isospline.Renderer(threads=1, width=256, height=256)
    renderer.render()  # warm-up
    start = time.process_time()
    renderer.render()
    single = time.process_time() - start
    size = int(256 * min(4.0, max(1.0, (0.4 / max(single, 1e-3)) ** 0.5)))  # about 0.4 s of CPU per render
    renderer.update(width=size, height=size)

    spans = {}

    def timed(name):
        begin = time.perf_counter()
        renderer.render()
        spans[name] = (begin, time.perf_counter())

    ratios = []
    for _ in range(4):  # the machine is shared: a clear margin in any of the tries
        start = time.perf_counter()
        renderer.render()
        renderer.render()
        sequential = time.perf_counter() - start
        threads = [threading.Thread(target=timed, args=(k,)) for k in (0, 1)]
        start = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        concurrent = time.perf_counter() - start
        # Held GIL: the second render could not begin before the first returned.
        (a0, a1), (b0, b1) = spans[0], spans[1]
        assert max(a0, b0) < min(a1, b1), "the two renders did not overlap: the GIL is held"
        ratios.append(concurrent / sequential)
        if ratios[-1] < 0.8:
            return
    load = os.getloadavg()[0]
    if load > 1.5 * os.cpu_count():
        pytest.skip(f"machine overloaded (load {load:.1f}): concurrent / sequential wall time {ratios}")
    pytest.fail(f"concurrent / sequential wall time: {ratios} (want < 0.8)")
