"""Helpers of the viewer tests: start `isospline view`, talk HTTP to it, check PNGs.

Only the standard library (ctest runs the tests with /usr/bin/python3), everything on loopback.
"""

import http.client
import json
import os
import struct
import subprocess
import tempfile
import time
import zlib

EXE = os.environ.get("ISOSPLINE_EXE", os.path.join(os.path.dirname(__file__), "../../build/isospline"))


class Viewer:
    """A running `isospline view --port 0 ...`; stop() sends a signal and returns the exit code."""

    def __init__(self, *args, timeout=30):
        self.proc = subprocess.Popen([EXE, "view", "--port", "0", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.url = self.proc.stdout.readline().strip()
        if not self.url.startswith("http://"):
            err = self.proc.stderr.read() if self.proc.poll() is not None else ""
            raise RuntimeError(f"isospline view printed {self.url!r} first: {err}")
        self.token = None
        printsToken = "--token" in args or not self.url.startswith("http://127.0.0.1:")
        line = self.proc.stdout.readline().strip() if printsToken else ""
        if line.startswith("token: "):
            self.token = line.split()[1]
        hostport = self.url[len("http://"):].rstrip("/")
        self.host, port = hostport.rsplit(":", 1)
        self.port = int(port)
        self.hostport = hostport

    def request(self, method, path, body=None, headers=None, timeout=60):
        """(status, headers dict with lower-case names, body bytes)."""
        conn = http.client.HTTPConnection(self.host, self.port, timeout=timeout)
        try:
            hdrs = {"Host": self.hostport}
            if self.token:
                hdrs["Authorization"] = "Bearer " + self.token
            hdrs.update(headers or {})
            hdrs = {k: v for k, v in hdrs.items() if v is not None}
            if isinstance(body, str):
                body = body.encode()
            conn.request(method, path, body=body, headers=hdrs)
            res = conn.getresponse()
            data = res.read()
            return res.status, {k.lower(): v for k, v in res.getheaders()}, data
        finally:
            conn.close()

    def get(self, path, **kw):
        return self.request("GET", path, **kw)

    def post(self, path, body, **kw):
        return self.request("POST", path, body=body, **kw)

    def scene(self):
        status, _, body = self.get("/api/scene")
        assert status == 200, body
        return body.decode()

    def stop(self, sig, timeout=10):
        self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self.proc.stdout.close()
            self.proc.stderr.close()


def render_png(scene_text, width, height, spp):
    """The bytes `isospline render SCENE --size WxH --spp S` writes for a scene given as text."""
    with tempfile.TemporaryDirectory() as tmp:
        scene = os.path.join(tmp, "scene.json")
        out = os.path.join(tmp, "out.png")
        with open(scene, "w") as f:
            f.write(scene_text)
        subprocess.run([EXE, "render", scene, "--size", f"{width}x{height}", "--spp", str(spp), "-o", out, "-q"],
                       check=True, timeout=60)
        with open(out, "rb") as f:
            return f.read()


def png_size(data):
    """(width, height) of a complete, valid 8-bit RGB PNG: every chunk's CRC checks and the
    decompressed image data has exactly one filter byte plus 3 bytes per pixel per row."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    at, idat, size, seen_end = 8, b"", None, False
    while at < len(data):
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        chunk = data[at + 8:at + 8 + length]
        (crc,) = struct.unpack(">I", data[at + 8 + length:at + 12 + length])
        assert zlib.crc32(kind + chunk) & 0xFFFFFFFF == crc, f"bad CRC in {kind}"
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", chunk[:10])
            assert (depth, colour) == (8, 2), "not 8-bit RGB"
            size = (w, h)
        elif kind == b"IDAT":
            idat += chunk
        elif kind == b"IEND":
            seen_end = True
        at += 12 + length
    assert seen_end and size, "truncated PNG"
    raw = zlib.decompress(idat)
    assert len(raw) == size[1] * (1 + 3 * size[0]), "image data of the wrong size"
    return size


def wait_until(predicate, timeout=10, step=0.05):
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return True
        time.sleep(step)
    return False


def as_json(body):
    return json.loads(body.decode())
