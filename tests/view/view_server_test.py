"""`isospline view` against the real executable on 127.0.0.1: every endpoint, bad input (400, scene
unchanged), oversized bodies, foreign Host headers, tokens, 50 concurrent images, cancellation
under rapid scene changes, and a clean stop on SIGINT / SIGTERM.

    ISOSPLINE_EXE=build/isospline /usr/bin/python3 -m pytest tests/view/view_server_test.py
"""

import concurrent.futures
import json
import re
import signal
import subprocess
import threading
import time

import pytest

from view_util import EXE, Viewer, as_json, png_size, render_png

SMALL = "width=64&height=48&spp=2"


@pytest.fixture(scope="module")
def viewer():
    v = Viewer()
    yield v
    if v.proc.poll() is None:
        v.stop(signal.SIGTERM)


def print_scene():
    return subprocess.run([EXE, "render", "--print-scene"], check=True, capture_output=True, text=True).stdout


def test_first_line_is_the_url(viewer):
    assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", viewer.url)
    assert viewer.token is None


def test_page_and_its_files(viewer):
    status, headers, body = viewer.get("/")
    assert status == 200 and headers["content-type"].startswith("text/html")
    assert b"viewer.js" in body and b"viewer.css" in body
    for path, kind in (("/viewer.js", "application/javascript"), ("/viewer.css", "text/css")):
        status, headers, body = viewer.get(path)
        assert status == 200 and headers["content-type"].startswith(kind) and body
    assert viewer.get("/api/nothing")[0] == 404
    assert viewer.get("/../../etc/passwd")[0] in (400, 404)


def test_get_scene_is_print_scene(viewer):
    assert viewer.scene() == print_scene()


def test_post_merges_key_by_key_and_surfaces_by_index(viewer):
    before = json.loads(viewer.scene())
    status, headers, body = viewer.post("/api/scene", '{"surfaces": [{"iso": 0.45}], "camera": {"azimuth": 40}}')
    assert status == 200, body
    after = as_json(body)
    assert after["surfaces"][0]["iso"] == 0.45
    assert after["surfaces"][0]["color"] == before["surfaces"][0]["color"]
    assert after["camera"]["azimuth"] == 40 and after["camera"]["elevation"] == before["camera"]["elevation"]
    assert body.decode() == viewer.scene()
    generation = int(headers["x-isospline-generation"])

    # A longer list adds a surface (palette colour); a null element removes one.
    status, headers, body = viewer.post("/api/scene", '{"surfaces": [{}, {"iso": 0.6, "opacity": 0.5}]}')
    assert status == 200, body
    two = as_json(body)["surfaces"]
    assert [s["iso"] for s in two] == [0.45, 0.6] and two[1]["color"] == [0.9, 0.55, 0.4]
    assert int(headers["x-isospline-generation"]) == generation + 1
    status, _, body = viewer.post("/api/scene", '{"surfaces": [{}, null]}')
    assert status == 200 and len(as_json(body)["surfaces"]) == 1

    # A new camera type replaces the camera; null removes a key (its default returns).
    status, _, body = viewer.post("/api/scene",
                                  '{"camera": {"type": "perspective", "eye": [0, -4, 1], "look_at": [0, 0, 0]}}')
    assert status == 200, body
    assert "azimuth" not in as_json(body)["camera"]
    status, _, body = viewer.post("/api/scene", '{"camera": {"type": "auto"}, "clip": {"box": [[-1, -1, -1], [1, 1, 0]]}}')
    assert status == 200 and as_json(body)["camera"]["azimuth"] == 30 and "box" in as_json(body)["clip"]
    status, _, body = viewer.post("/api/scene", '// comments are allowed\n{"clip": {"box": null}}')
    assert status == 200 and "box" not in as_json(body)["clip"]
    # Posting the whole effective scene back (a saved scene) changes nothing.
    whole = viewer.scene()
    status, _, body = viewer.post("/api/scene", whole)
    assert status == 200 and body.decode() == whole


@pytest.mark.parametrize("body, message", [
    ('{"image": {"width": 0', "request:1:"),                         # malformed JSON: the parser's position
    ("not json", "request:1:2: syntax error"),
    ("[1, 2]", "must be a JSON object"),
    ('{"image": {"width": 0}}', "request: /image/width: must be a positive integer"),
    ('{"surfces": []}', "request: /surfces: unknown key"),
    ('{"surfaces": [{"iso": "high"}]}', "request: /surfaces/0/iso"),
    ('{"surfaces": [5]}', "request: /surfaces/0: must be an object"),
    ('{"surfaces": [null]}', "request: /surfaces: must list at least one surface"),
    ('{"camera": {"elevation": 95}}', "request: /camera/elevation"),
    ('{"normals": "sobel"}', "request: /normals"),
    ('{"output": {"aovs": ["depth"]}}', "AOVs"),
    ('{"volume": {"size": 32}}', "/volume: the volume cannot be changed"),
    ('{"volume": {"path": "/etc/passwd"}}', "/volume: the volume cannot be changed"),
    ('{"volume": null}', "/volume: the volume cannot be changed"),
])
def test_bad_input_is_400_and_leaves_the_scene(viewer, body, message):
    before = viewer.scene()
    status, headers, data = viewer.post("/api/scene", body)
    assert status == 400, data
    assert headers["content-type"].startswith("application/json")
    assert message in as_json(data)["error"]
    assert viewer.scene() == before


def test_image_is_byte_identical_to_render(viewer):
    status, _, body = viewer.post("/api/scene", '{"surfaces": [{"iso": 0.55}, {"iso": 0.35, "opacity": 0.4}], '
                                                '"camera": {"azimuth": 75}, "shadows": true}')
    assert status == 200, body
    status, headers, png = viewer.get("/api/image.png?" + SMALL)
    assert status == 200 and headers["content-type"] == "image/png"
    assert png_size(png) == (64, 48)
    assert png == render_png(viewer.scene(), 64, 48, 2)
    # The scene's own size and spp when the query gives none.
    status, _, body = viewer.post("/api/scene", '{"image": {"width": 40, "height": 30}, "surfaces": [{}, null]}')
    assert status == 200, body
    status, _, png = viewer.get("/api/image.png")
    assert status == 200 and png == render_png(viewer.scene(), 40, 30, 1)


@pytest.mark.parametrize("query", ["width=0", "width=8193", "height=100000", "width=abc", "width=12.5",
                                   "spp=0", "spp=5000", "width=-3", "height="])
def test_bad_image_sizes_are_400(viewer, query):
    for path in ("/api/image.png?", "/api/frame.png?"):
        status, _, body = viewer.get(path + query)
        assert status == 400, (path, query, body)
        assert "error" in as_json(body)


def test_frame_stats_volume_camera(viewer):
    status, headers, png = viewer.get("/api/frame.png?width=32&height=24&spp=1")
    assert status == 200 and png_size(png) == (32, 24)
    assert int(headers["x-isospline-generation"]) >= 0
    status, _, body = viewer.get("/api/stats")
    stats = as_json(body)
    assert status == 200
    for key in ("rays", "callbacks", "roots", "root_iterations", "rays_per_s", "build_s", "render_s",
                "active_cells", "bvh_bytes", "peak_rss_bytes", "load_s", "prefilter_s", "bounds_s"):
        assert key in stats, key
    assert (stats["width"], stats["height"], stats["samples_per_pixel"], stats["kind"]) == (32, 24, 1, "frame")
    assert stats["rays"] > 0 and stats["active_cells"] > 0

    status, _, body = viewer.get("/api/volume")
    volume = as_json(body)
    assert status == 200 and volume["dims"] == [64, 64, 64]
    assert 0 <= volume["min"] < 0.1 and 0.9 < volume["max"] <= 1
    assert len(volume["histogram"]["counts"]) == 128 and sum(volume["histogram"]["counts"]) == 64 ** 3
    assert volume["world_box"] == [[-1, -1, -1], [1, 1, 1]]

    status, _, body = viewer.get("/api/camera")
    camera = as_json(body)
    assert status == 200 and camera["type"] == "perspective" and len(camera["eye"]) == 3
    assert camera["look_at"] == [0, 0, 0]


def test_oversized_body_is_refused(viewer):
    before = viewer.scene()
    big = '{"background": [0, 0, 0], "pad": "' + "x" * (1 << 20) + '"}'
    try:
        status, _, body = viewer.post("/api/scene", big)
        assert status == 413, body
    except (BrokenPipeError, ConnectionResetError):
        pass  # refused before the body was read: the server closed the connection
    # Just under the limit is read (and here refused by the parser for the unknown key).
    near = '{"pad": "' + "x" * ((1 << 20) - 100) + '"}'
    status, _, body = viewer.post("/api/scene", near)
    assert status == 400 and "/pad: unknown key" in as_json(body)["error"]
    assert viewer.scene() == before


@pytest.mark.parametrize("host", ["evil.example", "evil.example:{port}", "127.0.0.1:1", "127.0.0.2:{port}",
                                  "localhost.evil.example:{port}", ""])
def test_foreign_host_is_403(viewer, host):
    for path in ("/", "/api/scene", "/api/image.png?width=8&height=8"):
        status, _, body = viewer.get(path, headers={"Host": host.format(port=viewer.port)})
        assert status == 403, (host, path, body)
    status, _, _ = viewer.post("/api/scene", '{"camera": {"azimuth": 1}}',
                               headers={"Host": host.format(port=viewer.port)})
    assert status == 403


def test_localhost_host_is_accepted(viewer):
    assert viewer.get("/api/scene", headers={"Host": f"localhost:{viewer.port}"})[0] == 200


def test_50_concurrent_images(viewer):
    def fetch(i):
        size = 24 + (i % 5) * 8
        status, _, png = viewer.get(f"/api/image.png?width={size}&height={size}&spp={1 + i % 3}", timeout=120)
        return i, size, status, png

    with concurrent.futures.ThreadPoolExecutor(max_workers=50) as pool:
        results = list(pool.map(fetch, range(50)))
    assert len(results) == 50
    by_query = {}
    for i, size, status, png in results:
        assert status == 200, (i, png[:200])
        assert png_size(png) == (size, size)
        by_query.setdefault((size, i % 3), set()).add(png)
    assert all(len(v) == 1 for v in by_query.values())  # the same request gives the same bytes


def test_cancel_under_rapid_scene_changes(viewer):
    stop = threading.Event()
    statuses = []

    def frames():
        while not stop.is_set():
            status, _, png = viewer.get("/api/frame.png?width=160&height=120&spp=4")
            statuses.append(status)
            if status == 200:
                png_size(png)

    threads = [threading.Thread(target=frames) for _ in range(2)]
    for t in threads:
        t.start()
    try:
        for k in range(40):
            iso = 0.3 + 0.01 * k
            status, _, body = viewer.post("/api/scene", json.dumps(
                {"surfaces": [{"iso": iso}], "camera": {"azimuth": 10 * k}, "reconstruction":
                 "bspline-approx" if k % 10 == 5 else "bspline-interp"}))
            assert status == 200, body
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert statuses and set(statuses) <= {200, 409}, set(statuses)
    final = json.loads(viewer.scene())
    assert final["surfaces"][0]["iso"] == pytest.approx(0.69) and final["camera"]["azimuth"] == 390
    status, _, png = viewer.get("/api/image.png?width=72&height=56&spp=2")
    assert status == 200 and png == render_png(viewer.scene(), 72, 56, 2)


def test_a_newer_frame_cancels_the_one_in_flight(viewer):
    # A big slow frame, then a small one: the big one is cancelled (409), the small one arrives.
    results = {}

    def big():
        results["big"] = viewer.get("/api/frame.png?width=2048&height=2048&spp=16")[0]

    t = threading.Thread(target=big)
    t.start()
    time.sleep(1.0)  # the big frame is under way (it takes many seconds)
    status, _, png = viewer.get("/api/frame.png?width=16&height=16")
    t.join()
    assert status == 200 and png_size(png) == (16, 16)
    assert results["big"] == 409


def test_sigint_stops_cleanly():
    v = Viewer()
    assert v.get("/api/scene")[0] == 200
    assert v.stop(signal.SIGINT) == 0


def test_token_on_a_non_default_host():
    v = Viewer("--host", "127.0.0.2")
    try:
        assert re.fullmatch(r"http://127\.0\.0\.2:\d+/", v.url)
        assert v.token and re.fullmatch(r"[0-9a-f]{32}", v.token)
        host = {"Host": v.hostport}
        for path in ("/", "/api/scene", "/api/image.png?width=8&height=8", "/api/stats", "/api/volume"):
            status, headers, body = v.get(path, headers={**host, "Authorization": None})
            assert status == 401, path
            assert "www-authenticate" in headers
        assert v.get("/api/scene", headers={"Authorization": "Bearer wrong"})[0] == 401
        assert v.post("/api/scene", "{}", headers={"Authorization": None})[0] == 401
        assert v.get("/api/scene")[0] == 200  # Bearer header
        status, headers, _ = v.get("/?token=" + v.token, headers={"Authorization": None})
        assert status == 200 and headers["set-cookie"].startswith("isospline_token=" + v.token)
        cookie = {"Authorization": None, "Cookie": "isospline_token=" + v.token}
        assert v.get("/api/frame.png?width=8&height=8", headers=cookie)[0] == 200
        assert v.get("/api/scene?token=nope", headers={"Authorization": None})[0] == 401
        # The Host check applies with a token too.
        assert v.get("/api/scene", headers={"Host": "evil.example:%d" % v.port})[0] == 403
    finally:
        assert v.stop(signal.SIGTERM) == 0


def test_given_token():
    v = Viewer("--host", "127.0.0.2", "--token", "s3cret")
    try:
        assert v.token == "s3cret"
        assert v.get("/api/scene")[0] == 200
        assert v.get("/api/scene", headers={"Authorization": None})[0] == 401
    finally:
        assert v.stop(signal.SIGINT) == 0


@pytest.mark.parametrize("args, message", [
    (["no_such_scene.json"], "no_such_scene.json"),
    (["--volume", "no_such_volume.nrrd"], "no such file"),
    (["--port", "70000"], "--port"),
    (["--host", "192.0.2.1"], "cannot listen"),
])
def test_command_errors(args, message):
    r = subprocess.run([EXE, "view", *args], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1, r
    assert r.stderr.startswith("isospline: error: ") and message in r.stderr
    assert r.stdout == ""
