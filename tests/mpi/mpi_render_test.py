#!/usr/bin/python3
"""isospline-mpi against isospline (issue 18): the same scene rendered by `mpirun -np P
isospline-mpi render` and by `isospline render` gives the same image, the same --stats keys (plus
`ranks`), and a rank that cannot read its brick makes the job exit non-zero with rank 0's message
instead of hanging.

usage: mpi_render_test.py ISOSPLINE ISOSPLINE_MPI SOURCE_DIR SHARED_DATA [MPIRUN]
Cases needing ../shared/data (the CT head) are skipped when it is absent. Every run has a timeout.
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import OpenImageIO as oiio

EXE, MPI_EXE, SOURCE, SHARED = (os.path.abspath(a) for a in sys.argv[1:5])
MPIEXEC = sys.argv[5] if len(sys.argv) > 5 else "mpirun"
TIMEOUT = 120  # seconds per run; a hang fails the test instead of blocking CI
# One machine, possibly as root in a container: oversubscribe the cores, allow root, and use the
# shared-memory transport without the single-copy mechanism (CMA needs ptrace rights containers
# often lack).
MPIRUN = [MPIEXEC, "--oversubscribe", "--allow-run-as-root", "--mca", "btl", "self,vader",
          "--mca", "btl_vader_single_copy_mechanism", "none"]
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")
# The ASan build: Open MPI's components keep allocations past MPI_Finalize and are unloaded
# before LeakSanitizer runs, so their leaks show as "<unknown module>" that no suppression can
# match. Leak checking is off for the processes of this test only; address and UB checks stay on,
# and the library code isospline-mpi calls (bricks, region reads, brick frames, compositing) is
# leak-checked by the unit tests of the same ASan build.
ENV["ASAN_OPTIONS"] = ":".join(filter(None, [os.environ.get("ASAN_OPTIONS", ""), "detect_leaks=0"]))
failures = []


def check(ok, what):
    print(("ok      " if ok else "FAILED  ") + what)
    if not ok:
        failures.append(what)


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, env=ENV)
    return p.returncode, p.stdout, p.stderr


def render_single(args, out, stats):
    code, _, err = run([EXE, "render", *args, "-q", "--threads", "1", "-o", out, "--stats", stats])
    if code != 0:
        raise SystemExit(f"isospline render failed ({code}): {err}")


def render_mpi(ranks, args, out, stats):
    code, _, err = run([*MPIRUN, "-np", str(ranks), MPI_EXE, "render", *args, "-q", "--threads", "1", "-o", out,
                        "--stats", stats])
    if code != 0:
        raise SystemExit(f"isospline-mpi render -np {ranks} failed ({code}): {err}")
    return err


def image(path):
    i = oiio.ImageInput.open(path)
    if i is None:
        raise SystemExit(f"cannot read {path}")
    pixels = np.asarray(i.read_image(format="float" if path.endswith(".exr") else "uint8"), dtype=np.float64)
    names = list(i.spec().channelnames)
    i.close()
    return pixels, names


def compare(name, single, distributed, identical_at_least):
    """PNG: at most 1 of 255 per channel; EXR: RGBA within 1/255 and the AOVs' hit/miss the same;
    and the fraction of bit-identical pixels."""
    a, na = image(single)
    b, nb = image(distributed)
    check(na == nb and a.shape == b.shape, f"{name}: same channels {na}")
    if na != nb or a.shape != b.shape:
        return
    exr = single.endswith(".exr")
    colour = 4 if exr else a.shape[2]
    diff = np.abs(a[..., :colour] - b[..., :colour])
    limit = 1 / 255 if exr else 1
    same = np.all((a == b) | (np.isinf(a) & np.isinf(b)), axis=2).mean()
    print(f"        {name}: max colour difference {diff.max() * (1 if exr else 1 / 255):.3g}, "
          f"{same * 100:.3f}% of pixels identical")
    check(diff.max() <= limit, f"{name}: colour within 1/255 everywhere")
    check(same >= identical_at_least, f"{name}: at least {identical_at_least * 100:.1f}% of pixels bit-identical")
    if exr:
        depth = na.index("depth")
        hit_a, hit_b = np.isfinite(a[..., depth]), np.isfinite(b[..., depth])
        check((hit_a != hit_b).mean() <= 0.001, f"{name}: depth hit/miss agrees")
        both = hit_a & hit_b
        rel = np.abs(a[..., depth][both] - b[..., depth][both]) / np.maximum(1, np.abs(a[..., depth][both]))
        check(np.quantile(rel, 0.999) <= 1e-4 if rel.size else True, f"{name}: depth agrees")
        # Cells are named in the whole volume's index space, as single-node names them.
        cells = [na.index(c) for c in ("cell.i", "cell.j", "cell.k")]
        same_cell = np.all(a[..., cells] == b[..., cells], axis=2).mean()
        check(same_cell >= 0.995, f"{name}: the cell AOV agrees ({same_cell * 100:.2f}% of pixels)")


def stats_keys(name, single, distributed, ranks):
    s = json.load(open(single))
    d = json.load(open(distributed))
    missing = sorted(set(s) - set(d))
    check(not missing, f"{name}: --stats has the single-node keys (missing {missing})")
    check(len(d.get("ranks", [])) == ranks, f"{name}: --stats has one `ranks` entry per rank")
    per_rank = {"brick_cells", "brick_samples", "load_s", "prefilter_s", "bounds_s", "build_s", "render_s",
                "composite_s", "bytes_sent", "peak_rss_bytes"}
    check(all(per_rank <= set(r) for r in d.get("ranks", [])), f"{name}: each rank reports {sorted(per_rank)}")
    check(d["peak_rss_bytes"] == max(r["peak_rss_bytes"] for r in d["ranks"]), f"{name}: peak RSS is the largest rank's")
    check(d["rays"] == sum(r["rays"] for r in d["ranks"]), f"{name}: rays are the ranks' total")


def main():
    work = tempfile.mkdtemp(prefix="isospline_mpi_")
    try:
        def path(name):
            return os.path.join(work, name)

        # Volumes as attached raw NRRD files, so the ranks read their bricks by offset (generate
        # writes gzip, which only rank 0 can read whole; the generated-scene case below covers that).
        for kind, size in (("marschner-lobb", 64), ("sphere", 48)):
            for cmd in ([EXE, "generate", kind, "--size", str(size), "-o", path(f"{kind}_gz.nrrd")],
                        [EXE, "convert", path(f"{kind}_gz.nrrd"), path(f"{kind}.nrrd"), "--raw-encoding"]):
                code, _, err = run(cmd)
                if code != 0:
                    raise SystemExit(err)

        def volume(kind):
            return path(f"{kind}.nrrd")

        ml = [os.path.join(SOURCE, "scenes", "marschner_lobb.json"), "--volume", volume("marschner-lobb"),
              "--size", "160x160"]
        render_single(ml, path("ml.png"), path("ml.json"))
        render_single(ml, path("ml.exr"), path("ml_exr.json"))
        for ranks in (1, 2, 4):
            render_mpi(ranks, ml, path(f"ml_{ranks}.png"), path(f"ml_{ranks}.json"))
            compare(f"Marschner-Lobb PNG, {ranks} ranks", path("ml.png"), path(f"ml_{ranks}.png"), 0.999)
            stats_keys(f"Marschner-Lobb, {ranks} ranks", path("ml.json"), path(f"ml_{ranks}.json"), ranks)
        render_mpi(4, ml, path("ml_4.exr"), path("ml_4_exr.json"))
        compare("Marschner-Lobb EXR (all AOVs), 4 ranks", path("ml.exr"), path("ml_4.exr"), 0.99)

        # A sphere whose surface crosses every brick, close up in perspective; 3 ranks split unevenly.
        sphere_scene = path("sphere.json")
        with open(sphere_scene, "w") as f:
            json.dump({"volume": {"path": volume("sphere")}, "surfaces": [{"iso": 0.0, "color": [0.9, 0.55, 0.4]}],
                       "camera": {"type": "perspective", "eye": [1.2, -3.0, 1.6], "look_at": [0, 0, 0], "fov": 32},
                       "lights": [{"type": "directional", "direction": [-0.5, 1, -1], "intensity": 0.9},
                                  {"type": "headlight", "intensity": 0.3}],
                       "image": {"width": 192, "height": 192}}, f)
        render_single([sphere_scene], path("sphere.exr"), path("sphere.json.stats"))
        for ranks in (3, 4):
            render_mpi(ranks, [sphere_scene], path(f"sphere_{ranks}.exr"), path(f"sphere_{ranks}.json"))
            compare(f"sphere EXR, {ranks} ranks", path("sphere.exr"), path(f"sphere_{ranks}.exr"), 0.99)

        # The CT head: translucent skin (opacity 0.4) over bone, 2 samples per pixel. Its detached NRRD has 93 slice
        # files, which cannot be read by offset: rank 0 reads it and scatters the bricks.
        head = os.path.join(SOURCE, "scenes", "head.json")
        if os.path.isdir(os.path.join(SHARED, "vtk-headsq-quarter")):
            with open(head) as f:
                text = f.read()
            head_scene = path("head.json")
            scene = json.loads("\n".join(l for l in text.splitlines() if not l.lstrip().startswith("//")))
            scene["volume"]["path"] = os.path.join(SHARED, "vtk-headsq-quarter", "quarter.nhdr")
            scene["surfaces"][0]["opacity"] = 0.4
            # 2 samples per pixel (the scene's own): each sample is composited apart.
            scene["image"] = {"width": 160, "height": 160, "samples_per_pixel": 2}
            with open(head_scene, "w") as f:
                json.dump(scene, f)
            render_single([head_scene], path("head.exr"), path("head_exr.stats"))
            render_mpi(4, [head_scene], path("head_4.exr"), path("head_4_exr.json"))
            compare("CT head, skin 0.4 over bone, 2 spp, EXR, 4 ranks", path("head.exr"), path("head_4.exr"), 0.7)
        else:
            print("skipped the CT head: ../shared/data/vtk-headsq-quarter is missing")

        # A generated volume with shadows: rank 0 generates and scatters; shadows are brick-local.
        err = render_mpi(2, [os.path.join(SOURCE, "scenes", "sphere.json"), "--size", "96x96"], path("gen.png"),
                         path("gen.json"))
        check("brick-local" in err and err.count("shadows and ambient occlusion") == 1,
              "shadows: one warning from rank 0 that they are brick-local")

        # Failures: a truncated file makes every rank fail; rank 0 reports, the job exits non-zero.
        truncated = path("truncated.nrrd")
        shutil.copy(volume("marschner-lobb"), truncated)
        os.truncate(truncated, os.path.getsize(truncated) - 1000)
        code, _, err = run([*MPIRUN, "-np", "4", MPI_EXE, "render", "--volume", truncated, "--size", "64x64", "-q",
                            "-o", path("never.png")])
        check(code != 0 and "isospline-mpi: error:" in err and "truncated" in err and err.count("truncated:") == 1,
              f"truncated volume: exit {code}, one message from rank 0 ({err.strip().splitlines()[:1]})")
        check(not os.path.exists(path("never.png")), "truncated volume: no image written")
        # More ranks than the volume has cells: an error before anything is read or rendered.
        code, _, err = run([EXE, "generate", "sphere", "--size", "2", "-o", path("tiny.nrrd")])
        code, _, err = run([*MPIRUN, "-np", "2", MPI_EXE, "render", "--volume", path("tiny.nrrd"), "--iso", "0", "-q",
                            "-o", path("never.png")])
        check(code != 0 and "do not fit" in err, f"2 ranks for 1 cell: exit {code}, a layout error")
        # Usage errors exit 2, printed once.
        code, _, err = run([*MPIRUN, "-np", "2", MPI_EXE, "render", "--spp", "many"])
        check(code == 2 and err.count("many") == 1, f"bad usage: exit {code}, one message")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if failures:
        print(f"{len(failures)} checks failed")
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    main()
