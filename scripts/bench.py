#!/usr/bin/python3
"""Benchmark driver behind scripts/bench.sh: runs `isospline render --stats` over a matrix of
configurations and isospline_bench (Google Benchmark), writes CSVs, a markdown summary with the
headline ratios (each measured in this run), and plots. Every figure comes from this run."""
import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
EXE = os.path.join(ROOT, "build", "isospline")
MPI_EXE = os.path.join(ROOT, "build", "isospline-mpi")
# One machine, as root in containers: oversubscribe, allow root, shared memory without CMA.
MPIRUN = ["mpirun", "--oversubscribe", "--allow-run-as-root", "--mca", "btl", "self,vader",
          "--mca", "btl_vader_single_copy_mechanism", "none"]
BENCH = os.path.join(ROOT, "build", "tests", "isospline_bench")
DATA = os.path.join(ROOT, "..", "shared", "data")
OUT = os.path.join(ROOT, "results", "bench")


def run(cmd, **kw):
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}\n{proc.stderr.strip()}")
    return proc, wall


def generated(size, raw=False):
    """Marschner-Lobb at size^3 (gzip NRRD, or raw: the 4 GiB volume is read as a user's large float
    volume would be, without a decompression pass)."""
    path = os.path.join(OUT, "volumes", f"ml{size}{'_raw' if raw else ''}.nrrd")
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        run([EXE, "generate", "marschner-lobb", "--size", str(size), "-o", path + ".tmp.nrrd",
             *(["--raw-encoding"] if raw else [])])
        os.replace(path + ".tmp.nrrd", path)
    return path


def datasets(quick):
    """(name, scene, volume override or None, isovalue)."""
    ml_scene = os.path.join(ROOT, "scenes", "marschner_lobb.json")
    sets = [("ml64", ml_scene, generated(64), 0.5)]
    if not quick:
        sets.append(("ml256", ml_scene, generated(256), 0.5))
    head = os.path.join(DATA, "vtk-headsq-quarter", "quarter.nhdr")
    if os.path.exists(head):
        sets.append(("head-bone", os.path.join(ROOT, "scenes", "head.json"), head, 1150))
        if not quick:
            sets.append(("head-skin", os.path.join(ROOT, "scenes", "head.json"), head, 500))
    engine = os.path.join(DATA, "scivis-engine", "engine.nii.gz")
    if os.path.exists(engine) and not quick:
        sets.append(("engine", os.path.join(ROOT, "scenes", "engine.json"), engine, 90))
    abdomen = os.path.join(DATA, "totalsegmentator-example-ct", "example_ct.nii.gz")
    if os.path.exists(abdomen) and not quick:
        sets.append(("abdomen-bone", os.path.join(ROOT, "scenes", "abdomen.json"), abdomen, 300))
    return [(name, single_opaque_surface(name, scene, iso), volume, iso) for name, scene, volume, iso in sets]


def single_opaque_surface(name, scene, iso):
    """A copy of `scene` with one opaque surface at `iso` (the material of the scene's surface
    nearest in isovalue), so every dataset row measures one opaque surface: `--iso` alone keeps
    the first surface's opacity, and the CT scenes draw translucent skin first."""
    proc, _ = run([EXE, "render", scene, "--print-scene"])
    desc = json.loads(proc.stdout)
    nearest = min(desc["surfaces"], key=lambda surface: abs(surface["iso"] - iso))
    desc["surfaces"] = [{**nearest, "iso": iso, "opacity": 1.0}]
    path = os.path.join(OUT, "tmp", f"{name}.json")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(desc, f, indent=2)
    return path


_renders = {}


def render_cmd(scene, volume, iso, size, threads, image, stats_path, accel="embree", geometry="implicit",
               extra=()):
    cmd = [EXE, "render", scene, "--size", f"{size}x{size}", "--spp", "1", "--threads", str(threads),
           "--accel", accel, "--geometry", geometry, "--stats", stats_path, "--quiet", "-o", image, *extra]
    if iso is not None:  # None: the caller passes --iso-sweep in `extra`
        cmd += ["--iso", str(iso)]
    if volume:
        cmd += ["--volume", volume]
    return cmd


def render(scene, volume, iso, size, threads, accel="embree", geometry="implicit", out_ext="png",
           extra=()):
    """Renders once per distinct argument set: the matrix, accuracy and scaling sections ask for
    some of the same renders (ml64 at 512^2 up to four times in --quick); later asks reuse the
    first measurement and its image."""
    key = (scene, volume, iso, size, threads, accel, geometry, out_ext, tuple(extra))
    if key in _renders:
        return _renders[key]
    # EXRs are read back after later renders: each keeps its own file; PNGs are not read.
    image = os.path.join(OUT, "tmp", f"render{len(_renders) if out_ext == 'exr' else ''}.{out_ext}")
    stats = render_fresh(scene, volume, iso, size, threads, image, accel, geometry, extra)
    _renders[key] = (stats, image)
    return stats, image


def render_fresh(scene, volume, iso, size, threads, image, accel="embree", geometry="implicit", extra=()):
    """One render, never cached (the sections that take medians run the same render again)."""
    stats_path = os.path.join(OUT, "tmp_stats.json")
    os.makedirs(os.path.dirname(image), exist_ok=True)
    _, wall = run(render_cmd(scene, volume, iso, size, threads, image, stats_path, accel, geometry, extra))
    with open(stats_path) as f:
        stats = json.load(f)
    stats["wall_s"] = wall
    return stats


def median_stats(runs):
    """The median of every numeric key over the runs (frames and other lists are left out)."""
    keys = [k for k, v in runs[0].items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return {k: float(np.median([r[k] for r in runs])) for k in keys}


def write_csv(path, rows):
    if not rows:
        return
    keys = list(rows[0].keys())
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def depth_of(exr):
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(exr)
    spec = buf.spec()
    px = buf.get_pixels(oiio.FLOAT)
    return px[:, :, spec.channelindex("depth")]

LARGE_CT = os.path.join(ROOT, "results", "data", "large_ct.nrrd")
LARGE_CT_SOURCE = os.path.join(DATA, "totalsegmentator-example-ct", "example_ct.nii.gz")
VTK_PEER = os.path.join(ROOT, "scripts", "vtk_peer.py")
ABDOMEN_SCENE = os.path.join(ROOT, "scenes", "abdomen.json")
# The large CT's surfaces (HU): what a user of an abdomen CT looks at first.
LARGE_CT_SURFACES = [("bone", 300), ("skin", -500)]


def nrrd_voxels(path):
    with open(path, "rb") as f:
        head = f.read(4096).decode("latin-1")
    sizes = next(line for line in head.splitlines() if line.startswith("sizes:")).split(":", 1)[1].split()
    return int(np.prod([int(s) for s in sizes]))


def vtk_missing():
    """None when the VTK peer can run here, else why not (the sections then say so)."""
    if not shutil.which("Xvfb"):
        return "Xvfb is not installed (scripts/setup.sh installs xvfb)"
    proc = subprocess.run(["/usr/bin/python3", "-c", "import vtkmodules.vtkFiltersCore, vtkmodules.vtkRenderingOpenGL2"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return "python3-vtk9 is not importable by /usr/bin/python3 (scripts/setup.sh installs it)"
    return None


def vtk_peer(mode, volume, iso, threads, runs, **options):
    """scripts/vtk_peer.py in Debian's Python: its JSON result (the last line of its output)."""
    cmd = ["/usr/bin/python3", VTK_PEER, mode, volume, "--iso", str(iso), "--threads", str(threads),
           "--runs", str(runs)]
    for key, value in options.items():
        cmd += [f"--{key}", str(value)]
    proc, _ = run(cmd)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def mesh_ours(volume, iso, threads, spline=False):
    """One `isospline mesh VOLUME --iso V --samples` (classic marching cubes on the raw samples), or
    with `spline` the spline path at refine 1: the extraction time it prints (load, the field's
    prefilter and bounds, and the CGAL checks excluded, as the VTK side excludes its read), the
    field and bounds times (spline), and the triangle count. `mesh` has no --threads: on a
    machine with more cores than `threads` it runs under taskset to that many cores."""
    cmd = [EXE, "mesh", volume, "--iso", str(iso)] + ([] if spline else ["--samples"])
    if (os.cpu_count() or 1) > threads and shutil.which("taskset"):
        cmd = ["taskset", "-c", f"0-{threads - 1}"] + cmd
    proc, wall = run(cmd)
    out = dict(line.split(":", 1) for line in proc.stdout.splitlines() if ":" in line)
    result = {"mc_s": float(out["extraction"].split()[0]), "process_wall_s": wall,
              "triangles": int(out["triangles"]), "vertices": int(out["vertices"])}
    if spline:
        setup = out["input"].rsplit("(field ", 1)[1]
        result["field_s"] = float(setup.split()[0])
        result["bounds_s"] = float(setup.split("bounds ")[1].split()[0])
    return result


def large_ct_section(quick, threads, summary):
    """Issue 13's large CT: ours to the first 1024^2 image (median of runs), its memory and a new
    isovalue's cost, against VTK's path to its first image of the same surface."""
    summary += ["## Large CT", ""]
    if not os.path.exists(LARGE_CT_SOURCE) and not os.path.exists(LARGE_CT):
        summary += [f"Skipped: the source CT `{os.path.relpath(LARGE_CT_SOURCE, ROOT)}` is missing.", ""]
        return [], []
    run(["/usr/bin/python3", os.path.join(ROOT, "scripts", "make_large_ct.py"), LARGE_CT])
    voxels = nrrd_voxels(LARGE_CT)
    # First images (ours and VTK's): median of 3 in both modes. The new-isovalue sweep: 3 in full
    # runs, 1 in --quick (it repeats a whole first image before its second frame).
    runs, sweeps = 3, (1 if quick else 3)
    why_not_vtk = vtk_missing()
    ours_rows, vtk_rows = [], []
    for label, iso in LARGE_CT_SURFACES:
        scene = single_opaque_surface(f"large-ct-{label}", ABDOMEN_SCENE, iso)
        image = os.path.join(OUT, f"large_ct_{label}.png")
        first_runs = [render_fresh(scene, LARGE_CT, iso, 1024, threads, image) for _ in range(runs)]
        first = median_stats(first_runs)
        # A sweep of two isovalues: frame 2 reuses the field and the bounds computed for frame 1.
        sweep_image = os.path.join(OUT, "tmp", f"large_ct_{label}_sweep.png")
        second = []
        for _ in range(sweeps):
            stats = render_fresh(scene, LARGE_CT, None, 1024, threads, sweep_image,
                                 extra=("--iso-sweep", f"{iso}:{iso + 10}:2"))
            second.append(stats["frames"][1])
        frame2 = median_stats(second)
        new_iso = float(np.median([f["bounds_s"] + f["build_s"] + f["render_s"] + f["write_s"] for f in second]))
        ours_rows.append({"surface": label, "iso": iso, "runs": runs, "sweeps": sweeps, "voxels": voxels, **first,
                          "bytes_per_voxel": first["peak_rss_bytes"] / voxels,
                          "bytes_per_voxel_without_bvh": (first["peak_rss_bytes"] - first["bvh_bytes"]) / voxels,
                          "total_s_runs": " ".join(f"{r['total_s']:.2f}" for r in first_runs),
                          "new_iso_s": new_iso, "new_iso_active_cells": frame2["active_cells"],
                          "new_iso_macrocells_computed": frame2.get("bounds_macrocells_computed", 0),
                          "new_iso_macrocells_reused": frame2.get("bounds_macrocells_reused", 0)})
        print(f"bench: large CT {label}: total {first['total_s']:.2f} s, new iso {new_iso:.2f} s", file=sys.stderr)
        if why_not_vtk is None:
            try:
                v = vtk_peer("first-image", LARGE_CT, iso, threads, runs, size=1024,
                             png=os.path.join(OUT, f"vtk_large_ct_{label}.png"))
            except RuntimeError as e:
                v = {"error": str(e).strip().splitlines()[-1]}
            v["first_image_s_runs"] = " ".join(f"{r['first_image_s']:.2f}" for r in v.pop("per_run", []))
            vtk_rows.append({**v, "surface": label, "iso": iso,
                             "ours_over_vtk": first["total_s"] / v["first_image_s"] if "first_image_s" in v else None})
            if "first_image_s" in v:
                print(f"bench: VTK large CT {label}: first image {v['first_image_s']:.2f} s", file=sys.stderr)
    write_csv(os.path.join(OUT, "large_ct.csv"), ours_rows)
    write_csv(os.path.join(OUT, "vtk_first_image.csv"), vtk_rows)

    runs_note = (f"first images: median of {runs} runs each (ours and VTK's); new isovalue: "
                 + ("1 sweep (`--quick`: one run, not the median of 3 that the targets ask for)" if sweeps == 1
                    else f"median of {sweeps} sweeps"))
    summary += [f"`results/data/large_ct.nrrd` ({voxels / 1e6:.0f} M int16 voxels, made by "
                "`scripts/make_large_ct.py`), 1024x1024, 1 sample per pixel, one opaque surface, "
                f"{threads} threads, {runs_note}. Images: `large_ct_bone.png`, `large_ct_skin.png`"
                f"{', `vtk_large_ct_bone.png`, `vtk_large_ct_skin.png`' if vtk_rows else ''}.", "",
                "| surface | iso | total s | total s per run | process wall s | load s | prefilter s | bounds s | build s | render s | write s | active cells | peak RSS MiB | B/voxel | (RSS - BVH) B/voxel | new isovalue s |",
                "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in ours_rows:
        summary.append(f"| {r['surface']} | {r['iso']} | {r['total_s']:.2f} | {r['total_s_runs']} | {r['wall_s']:.2f} | {r['load_s']:.2f} | {r['prefilter_s']:.2f} | "
                       f"{r['bounds_s']:.2f} | {r['build_s']:.2f} | {r['render_s']:.2f} | {r['write_s']:.2f} | "
                       f"{r['active_cells']:.0f} | {r['peak_rss_bytes'] / 2**20:.0f} | {r['bytes_per_voxel']:.2f} | "
                       f"{r['bytes_per_voxel_without_bvh']:.2f} | {r['new_iso_s']:.2f} |")
    summary += ["", "New isovalue: `--iso-sweep ISO:ISO+10:2`, frame 2's bounds + build + render + write "
                "(the field kept; macrocell bounds computed / reused in frame 2: " +
                ", ".join(f"{r['surface']} {r['new_iso_macrocells_computed']:.0f} / {r['new_iso_macrocells_reused']:.0f}"
                          for r in ours_rows) + "). B/voxel: peak RSS / voxels. Process wall: the command measured from outside, "
                "with the process start (the dynamic loader) and the teardown that total_s leaves out. "
                "Each column is its own median over the runs.", ""]
    if why_not_vtk is not None:
        summary += [f"VTK peer skipped: {why_not_vtk}.", ""]
    elif vtk_rows:
        ok = [v for v in vtk_rows if "first_image_s" in v]
        summary += ["## Large CT: VTK's path to the first image (same volume, isovalue, image size and threads)", "",
                    "| surface | iso | VTK first image s | per run | read s | Flying Edges s | render s | read back + PNG s | process wall s | triangles | ours total_s / VTK |",
                    "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for v in vtk_rows:
            if "first_image_s" not in v:
                summary.append(f"| {v['surface']} | {v['iso']} | failed: {v['error']} | | | | | | | | |")
                continue
            summary.append(f"| {v['surface']} | {v['iso']} | {v['first_image_s']:.2f} | {v['first_image_s_runs']} | {v['read_s']:.2f} | {v['fe_s']:.2f} | "
                           f"{v['render_s']:.2f} | {v['readback_write_s']:.2f} | {v['process_wall_s']:.2f} | {v['triangles']} | {v['ours_over_vtk']:.2f} |")
        if ok:
            v = ok[0]
            summary += ["", f"VTK {v['vtk_version']}: `{v['reader']}`, `vtkFlyingEdges3D` (normals on), SMP backend "
                        f"{v['smp_backend']} with {v['smp_threads']} threads; `{v['window_class']}` ({v['rendering_backend']}) "
                        f"on Xvfb, OpenGL renderer \"{v['gl_renderer']}\" ({v['gl_version']}), LP_NUM_THREADS={threads}; "
                        "the frame read back with `vtkWindowToImageFilter` and written with `vtkPNGWriter`. "
                        "VTK's first image runs from the reader's start to the PNG written (its process wall "
                        "adds Python's start, the VTK imports and the teardown, left out of the ratio); our total_s runs from "
                        "the command's start to the PNG written. VTK's render is the first `Render()` (context, shaders, "
                        "upload); llvmpipe finishes drawing during the read back.", ""]
    # The targets, each from the rows above.
    summary += ["## Large CT: issue 13 targets", "", "| target | " + " | ".join(r["surface"] for r in ours_rows) + " |",
                "|---|" + "---:|" * len(ours_rows)]
    mark = lambda value, limit, fmt: f"{format(value, fmt)} ({'met' if value <= limit else 'not met'})"
    summary.append("| total_s <= 5 s | " + " | ".join(mark(r["total_s"], 5, ".2f") for r in ours_rows) + " |")
    if vtk_rows:
        summary.append("| ours / VTK first image <= 0.35 | " + " | ".join(
            mark(v["ours_over_vtk"], 0.35, ".2f") if v.get("ours_over_vtk") else "-" for v in vtk_rows) + " |")
    summary.append("| new isovalue <= 1.0 s | " + " | ".join(mark(r["new_iso_s"], 1.0, ".2f") for r in ours_rows) + " |")
    summary.append("| (peak RSS - BVH) / voxel <= 10 B | " + " | ".join(
        mark(r["bytes_per_voxel_without_bvh"], 10, ".2f") for r in ours_rows) + " |")
    summary.append("")
    return ours_rows, vtk_rows


def large_ml_section(threads, summary):
    """Issue 13's Marschner-Lobb 1024^3 float (4 GiB of samples): full runs only, one run."""
    ml_scene = single_opaque_surface("ml1024", os.path.join(ROOT, "scenes", "marschner_lobb.json"), 0.5)
    volume = generated(1024, raw=True)
    r = render_fresh(ml_scene, volume, 0.5, 1024, threads, os.path.join(OUT, "ml1024.png"))
    # Issue 14's locality target: the render rate at 1024^3 against 256^3, same scene, image and
    # threads, and the same BVH quality and cell boxes at both sizes. "auto" chose low at 1024^3
    # (8 candidate cells per ray) with whole cell boxes (its first-image mode), and would pick
    # medium at 256^3, so both sizes render at an explicit low (clipped boxes) for this ratio:
    # one more 1024^3 render, then medians of 3 at 256^3.
    locality = ("--bvh-quality", "low")
    large = render_fresh(ml_scene, volume, 0.5, 1024, threads, os.path.join(OUT, "tmp", "ml1024_low.png"), extra=locality)
    small = [render_fresh(ml_scene, generated(256, raw=True), 0.5, 1024, threads, os.path.join(OUT, "tmp", "ml256_raw.png"),
                          extra=locality)
             for _ in range(3)]
    rate256 = float(np.median([s["rays_per_s"] for s in small]))
    row = {"size": 1024, "voxels": 1024 ** 3, **r, "rays_per_s_256": rate256, "rays_per_s_1024_low": large["rays_per_s"],
           "rate_256_over_1024": rate256 / large["rays_per_s"]}
    write_csv(os.path.join(OUT, "ml1024.csv"), [row])
    summary += ["## Marschner-Lobb 1024^3 (4 GiB of float samples)", "",
                f"A raw NRRD, one run, 1024x1024, one opaque surface at 0.5, {threads} threads. Targets (issue 13): total_s <= 60 s, "
                "peak RSS <= 10 GiB.", "",
                "| total s | setup s | load s | prefilter s | bounds s | build s | render s | active cells | BVH MiB | peak RSS GiB | Mrays/s |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
                f"| {r['total_s']:.1f} | {r['setup_s']:.1f} | {r['load_s']:.1f} | {r['prefilter_s']:.1f} | {r['bounds_s']:.1f} | "
                f"{r['build_s']:.1f} | {r['render_s']:.2f} | {r['active_cells']} | {r['bvh_bytes'] / 2**20:.0f} | "
                f"{r['peak_rss_bytes'] / 2**30:.2f} | {r['rays_per_s'] / 1e6:.2f} |", "",
                f"First image: BVH quality {r.get('bvh_quality', '?')}, cell boxes {r.get('cell_boxes', '?')} (auto). "
                f"Render rate at an explicit low BVH quality (clipped boxes), same scene, image and threads: 1024^3 "
                f"{large['rays_per_s'] / 1e6:.2f} Mrays/s, 256^3 {rate256 / 1e6:.2f} Mrays/s (median of 3), "
                f"{row['rate_256_over_1024']:.2f}x the 1024^3 rate (issue 14: within 1.5x, "
                f"{'met' if row['rate_256_over_1024'] <= 1.5 else 'not met'}).", ""]
    return row


def mesh_peer_section(quick, threads, summary):
    """Issue 14's peer row: marching cubes on the raw samples, ours against vtkFlyingEdges3D on
    the same volume, isovalue and thread count."""
    summary += ["## Marching cubes vs VTK Flying Edges", ""]
    why_not = vtk_missing()
    if why_not is not None:
        summary += [f"Skipped: {why_not}.", ""]
        return []
    sets = [("ml256", generated(256), 0.5)]
    head = os.path.join(DATA, "vtk-headsq-quarter", "quarter.nhdr")
    if os.path.exists(head):
        sets.append(("head-bone", head, 1150))
        if not quick:
            sets.append(("head-skin", head, 500))
    engine = os.path.join(DATA, "scivis-engine", "engine.nii.gz")
    if os.path.exists(engine) and not quick:
        sets.append(("engine", engine, 90))
    abdomen = os.path.join(DATA, "totalsegmentator-example-ct", "example_ct.nii.gz")
    if os.path.exists(abdomen):
        sets.append(("abdomen-bone", abdomen, 300))
    if os.path.exists(LARGE_CT):
        sets += [(f"large-ct-{label}", LARGE_CT, iso) for label, iso in LARGE_CT_SURFACES[:1 if quick else 2]]
    rows = []
    for name, volume, iso in sets:
        # Alternated, one run of each per round, so that a change of the shared machine's load
        # falls on all three alike; medians over the rounds. Extractions of a few milliseconds
        # (the 256x256x93 head) move by a millisecond from run to run: 9 rounds there, 3 else.
        samples, spline, vtk = [], [], []
        rounds = 3
        while len(samples) < rounds:
            samples.append(mesh_ours(volume, iso, threads))
            vtk.append(vtk_peer("fe", volume, iso, threads, 1))
            spline.append(mesh_ours(volume, iso, threads, spline=True))
            if len(samples) == 1 and max(samples[0]["mc_s"], vtk[0]["fe_s"]) < 0.02:
                rounds = 9
        med = lambda runs, key: float(np.median([r[key] for r in runs]))
        v = vtk[0]
        ours_s, vtk_s, spline_s = med(samples, "mc_s"), med(vtk, "fe_s"), med(spline, "mc_s")
        bounds_s = med(spline, "bounds_s")
        row = {"dataset": name, "iso": iso, "rounds": rounds, "ours_mc_s": ours_s,
               "ours_mc_per_run_s": [r["mc_s"] for r in samples],
               "ours_process_wall_s": med(samples, "process_wall_s"), "vtk_fe_s": vtk_s,
               "vtk_fe_per_run_s": [r["fe_s"] for r in vtk],
               # The ratios are medians of each round's own ratio: a round runs the three side by
               # side, so a burst of the shared machine's load falls on both terms of its ratio,
               # where a ratio of medians can pair a quiet run of one with a loaded run of the other.
               "ours_over_vtk": float(np.median([a["mc_s"] / b["fe_s"] for a, b in zip(samples, vtk)])),
               "ours_triangles": samples[0]["triangles"], "ours_vertices": samples[0]["vertices"],
               "vtk_triangles": v["triangles"], "vtk_points": v["points"],
               "triangle_diff_pct": 100 * (samples[0]["triangles"] - v["triangles"]) / max(v["triangles"], 1),
               "spline_mc_s": spline_s, "spline_bounds_s": bounds_s, "spline_field_s": med(spline, "field_s"),
               "spline_triangles": spline[0]["triangles"],
               "spline_over_samples": float(np.median([a["mc_s"] / b["mc_s"] for a, b in zip(spline, samples)])),
               "spline_with_bounds_over_samples": float(np.median([(a["mc_s"] + a["bounds_s"]) / b["mc_s"]
                                                                   for a, b in zip(spline, samples)])),
               "vtk_reader": v["reader"], "vtk_scalar_type": v["scalar_type"],
               "smp_backend": v["smp_backend"], "smp_threads": v["smp_threads"], "vtk_version": v["vtk_version"]}
        # Integer samples at an integer isovalue: VTK puts a sample equal to iso inside (>=), we
        # put it outside (>). VTK at iso + 0.5 has our inside set, so what differs then is the
        # treatment of ambiguous cells alone.
        if v["scalar_type"] not in ("float", "double") and float(iso).is_integer():
            same_set = vtk_peer("fe", volume, iso + 0.5, threads, 1)
            row["vtk_triangles_same_inside"] = same_set["triangles"]
            row["triangle_diff_same_inside_pct"] = (100 * (samples[0]["triangles"] - same_set["triangles"])
                                                     / max(same_set["triangles"], 1))
        rows.append(row)
        print(f"bench: marching cubes {name}: ours {ours_s:.3f} s, VTK {vtk_s:.3f} s, spline {spline_s:.3f} s "
              f"(+ bounds {bounds_s:.3f} s)", file=sys.stderr)
    write_csv(os.path.join(OUT, "vtk_flying_edges.csv"), rows)
    summary += [f"`isospline mesh VOLUME --iso V --samples` (its printed extraction time: load and the CGAL checks "
                f"excluded) against `vtkFlyingEdges3D` (`scripts/vtk_peer.py fe`: normals on, scalars on, the read "
                f"excluded) in VTK {rows[0]['vtk_version'] if rows else '-'}, {threads} threads on both sides (VTK SMP "
                f"backend {rows[0]['smp_backend'] if rows else '-'}). Both times cover the same work: classify, "
                "generate points, per-point normals and triangles into the output arrays, from samples in memory. "
                "Median of 3 rounds (9 where both extractions take under 20 ms; the rounds column of "
                "vtk_flying_edges.csv), each running ours, VTK and our spline path once in turn (the machine is "
                "shared); the times are medians over the rounds, the ratios medians of each round's ratio. Targets (issue 14): ours / VTK <= 1.0, triangle counts within 0.1%; the spline path at "
                "refine 1 (`isospline mesh VOLUME --iso V`, interpolation spline) <= 2x the samples path.", "",
                "| dataset | iso | ours s | VTK Flying Edges s | ours / VTK | our triangles | VTK triangles | difference | VTK at iso+0.5 (our inside set) | difference |",
                "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        same = (f"{r['vtk_triangles_same_inside']} | {r['triangle_diff_same_inside_pct']:+.3f}%"
                if "vtk_triangles_same_inside" in r else "- | -")
        summary.append(f"| {r['dataset']} | {r['iso']} | {r['ours_mc_s']:.3f} | {r['vtk_fe_s']:.3f} | {r['ours_over_vtk']:.2f} | "
                       f"{r['ours_triangles']} | {r['vtk_triangles']} | {r['triangle_diff_pct']:+.2f}% | {same} |")
    summary += ["", "Where the counts differ: a sample equal to the isovalue (integer CT data at an integer isovalue) is "
                "outside for us (inside iff value > iso) and inside for Flying Edges (value >= iso); the last two "
                "columns give VTK the same inside set (iso + 0.5 on integer data), and what remains is our resolution "
                "of ambiguous faces (asymptotic decider, and a vertex of its own at the centroid where a loop has no "
                "admissible triangulation; src/mesh/marching_cubes.cpp) against Flying Edges' plain case table.", "",
                "Spline marching cubes at refine 1 (`isospline mesh VOLUME --iso V`): its extraction time, and the "
                "macrocell bounds it is fed by (made once per field, kept across isovalues, as the prefilter is; "
                "printed apart by `mesh`).", "",
                "| dataset | samples s | spline s | spline / samples | bounds s | (spline + bounds) / samples | field s (prefilter; with the file's read for raw data) | spline triangles |",
                "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        summary.append(f"| {r['dataset']} | {r['ours_mc_s']:.3f} | {r['spline_mc_s']:.3f} | {r['spline_over_samples']:.2f} | "
                       f"{r['spline_bounds_s']:.3f} | {r['spline_with_bounds_over_samples']:.2f} | {r['spline_field_s']:.3f} | "
                       f"{r['spline_triangles']} |")
    summary.append("")
    return rows


def mpi_section(quick, summary):
    """Issue 18 on one 2-core machine: isospline-mpi at P = 1, 2, 4, 8 ranks, weak scaling simulated
    (Marschner-Lobb with about the same voxels per rank: N = 96 P^(1/3)), bytes composited and
    per-rank memory (wall times are not meaningful with 8 ranks on 2 cores); then the large CT's
    largest-rank peak RSS at P = 4 against single-node's (target <= 0.4)."""
    summary += ["## MPI: simulated weak scaling and per-rank memory (issue 18)", ""]
    if not os.path.exists(MPI_EXE) or not shutil.which("mpirun"):
        summary += ["Skipped: `build/isospline-mpi` or `mpirun` is missing (install libopenmpi-dev openmpi-bin).", ""]
        return
    ml_scene = os.path.join(ROOT, "scenes", "marschner_lobb.json")
    stats_path = os.path.join(OUT, "tmp_mpi_stats.json")
    image_size = 512
    rows = []
    for ranks in (1, 2, 4, 8):
        n = int(round(96 * ranks ** (1 / 3)))
        volume = generated(n, raw=True)
        image = os.path.join(OUT, "tmp", f"mpi_ml_{ranks}.png")
        os.makedirs(os.path.dirname(image), exist_ok=True)
        _, wall = run([*MPIRUN, "-np", str(ranks), MPI_EXE, "render", ml_scene, "--volume", volume,
                       "--size", f"{image_size}x{image_size}", "--spp", "1", "--threads", "1", "-q", "-o", image, "--stats", stats_path])
        with open(stats_path) as f:
            st = json.load(f)
        per_rank = st["ranks"]
        brick_voxels = [np.prod([h - l + 1 for l, h in zip(r["brick_samples"]["lo"], r["brick_samples"]["hi"])])
                        for r in per_rank]
        rows.append({"ranks": ranks, "volume_n": n, "voxels_per_rank": n ** 3 / ranks,
                     "brick_voxels_max": max(brick_voxels), "ghost_overhead": max(brick_voxels) / (n ** 3 / ranks) - 1,
                     "bytes_sent_total": st["bytes_sent"], "bytes_sent_max_rank": max(r["bytes_sent"] for r in per_rank),
                     "peak_rss_max_mib": st["peak_rss_bytes"] / 2**20,
                     "peak_rss_mean_mib": float(np.mean([r["peak_rss_bytes"] for r in per_rank])) / 2**20,
                     "composite_s": st["composite_s"], "wall_s": wall})
        print(f"bench: mpi P={ranks}: {st['bytes_sent'] / 2**20:.1f} MiB sent, peak {st['peak_rss_bytes'] / 2**20:.0f} MiB",
              file=sys.stderr)
    write_csv(os.path.join(OUT, "mpi_weak_scaling.csv"), rows)
    summary += [f"Marschner-Lobb at N = 96 P^(1/3) (about {96 ** 3 / 1e6:.2f} M voxels per rank), {image_size}x{image_size} PNG "
                "(colour-only layers: 16 B per pixel), 1 thread per rank, all ranks on this machine. Wall time "
                "is shown but not meaningful (up to 8 ranks share 2 cores).", "",
                "| P | N | brick voxels (max, with ghosts) | ghost overhead | bytes sent (all ranks) | bytes sent (largest rank) "
                "| peak RSS max MiB | peak RSS mean MiB | composite s | wall s |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        summary.append(f"| {r['ranks']} | {r['volume_n']} | {r['brick_voxels_max']:.0f} | {r['ghost_overhead'] * 100:.0f}% | "
                       f"{r['bytes_sent_total']} | {r['bytes_sent_max_rank']} | {r['peak_rss_max_mib']:.0f} | "
                       f"{r['peak_rss_mean_mib']:.0f} | {r['composite_s']:.3f} | {r['wall_s']:.2f} |")
    summary += ["", "Each rank but 0 sends its layer once along the k-d tree, only the pixel window its subtree's "
                "bricks project to: at most (P - 1) x pixels x 16 B per frame in all (docs/mpi.md, \"Bytes per "
                "frame and weak scaling\").", ""]

    if not os.path.exists(LARGE_CT):
        summary += ["Large CT memory: skipped (`results/data/large_ct.nrrd` is missing; `scripts/make_large_ct.py` makes it).", ""]
        return
    scene = single_opaque_surface("mpi-large-ct-bone", ABDOMEN_SCENE, 300)
    image = os.path.join(OUT, "tmp", "mpi_large_ct.png")
    ct_rows = []
    single = render_fresh(scene, LARGE_CT, 300, 1024, 2, image)
    for ranks in (4,) if quick else (2, 4):
        run([*MPIRUN, "-np", str(ranks), MPI_EXE, "render", scene, "--volume", LARGE_CT, "--size", "1024x1024",
             "--spp", "1", "--threads", "1", "-q", "-o", image, "--stats", stats_path])
        with open(stats_path) as f:
            st = json.load(f)
        ct_rows.append({"ranks": ranks, "single_peak_mib": single["peak_rss_bytes"] / 2**20,
                        "rank_peak_max_mib": st["peak_rss_bytes"] / 2**20,
                        "ratio": st["peak_rss_bytes"] / single["peak_rss_bytes"],
                        "active_cells_per_rank": " ".join(str(r["active_cells"]) for r in st["ranks"]),
                        "bytes_sent_total": st["bytes_sent"]})
    write_csv(os.path.join(OUT, "mpi_large_ct.csv"), ct_rows)
    summary += ["Large CT (bone, iso 300, 1024x1024, 1 sample per pixel, PNG; single-node as in the large CT section): the largest rank's peak RSS against single-node's "
                "(target at P = 4: <= 0.4).", "",
                "| P | single-node peak MiB | largest rank peak MiB | ratio | active cells per rank | bytes sent |",
                "|---:|---:|---:|---:|---|---:|"]
    for r in ct_rows:
        summary.append(f"| {r['ranks']} | {r['single_peak_mib']:.0f} | {r['rank_peak_max_mib']:.0f} | {r['ratio']:.3f} | "
                       f"{r['active_cells_per_rank']} | {r['bytes_sent_total']} |")
    summary.append("")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="a subset that finishes in about 5 minutes")
    ap.add_argument("--mpi-only", action="store_true",
                    help="only the MPI section (results/bench/mpi_summary.md), about a minute")
    args = ap.parse_args()
    quick = args.quick
    os.makedirs(OUT, exist_ok=True)
    if args.mpi_only:
        summary = ["# MPI benchmark", "", f"Generated by `scripts/bench.py --mpi-only` on {time.strftime('%Y-%m-%d %H:%M')}, "
                   f"{os.cpu_count()} cores.", ""]
        mpi_section(quick, summary)
        with open(os.path.join(OUT, "mpi_summary.md"), "w") as f:
            f.write("\n".join(summary) + "\n")
        print("\n".join(summary))
        return
    size = 512 if quick else 1024
    thread_counts = [2] if quick else [1, 2]
    accels = ["embree", "dda", "march"]
    summary = ["# Benchmark summary", "",
               f"Generated by `scripts/bench.sh{' --quick' if quick else ''}` on {time.strftime('%Y-%m-%d %H:%M')}, "
               f"{os.cpu_count()} cores, images {size}x{size}, 1 sample per pixel; load average "
               f"{os.getloadavg()[0]:.1f} at the start (the machine is shared: figures move with its load).", ""]

    # The dataset list writes a scene copy per dataset (a subprocess each): built once.
    sets = datasets(quick)

    # 1. Render matrix. Throughput rows trace at its best: the cell BVH at medium, as the viewer
    # builds it (the command line's default, low, is for the time to a first image: the large CT
    # section measures that; docs/renderer.md, "BVH quality").
    rows = []
    for name, scene, volume, iso in sets:
        for threads in thread_counts:
            for accel in accels:
                stats, _ = render(scene, volume, iso, size, threads, accel, extra=("--bvh-quality", "medium"))
                rows.append({"dataset": name, "iso": iso, "geometry": "implicit", "accel": accel,
                             "threads": threads, **stats})
            stats, _ = render(scene, volume, iso, size, threads, "embree", "mesh")
            rows.append({"dataset": name, "iso": iso, "geometry": "mesh", "accel": "embree",
                         "threads": threads, **stats})
            print(f"bench: {name} threads={threads} done", file=sys.stderr)
    for r in rows:
        r["callbacks_per_ray"] = r["callbacks"] / max(r["rays"], 1)
        r["bvh_bytes_per_active_cell"] = r["bvh_bytes"] / max(r["active_cells"], 1)
        r["time_to_image_s"] = r["build_s"] + r["render_s"]
    write_csv(os.path.join(OUT, "renders.csv"), rows)

    summary += ["## Renders", "",
                "| dataset | geometry | accel | threads | Mrays/s | callbacks/ray | build s | render s | active cells | BVH B/cell | peak RSS MiB |",
                "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        summary.append(f"| {r['dataset']} | {r['geometry']} | {r['accel']} | {r['threads']} | "
                       f"{r['rays_per_s'] / 1e6:.2f} | {r['callbacks_per_ray']:.2f} | {r['build_s']:.3f} | "
                       f"{r['render_s']:.3f} | {r['active_cells'] or '-'} | "
                       f"{format(r['bvh_bytes_per_active_cell'], '.0f') if r['active_cells'] else '-'} | "
                       f"{r['peak_rss_bytes'] / 2**20:.0f} |")
    isas = sorted({r.get("root_isa", "?") for r in rows if r["geometry"] == "implicit"})
    targets = sorted({r.get("callback_target", "?") for r in rows if r["geometry"] == "implicit" and r["accel"] == "embree"})
    summary += ["", "Mesh rows: the surface drawn as marching-cubes triangles (refine 1) through Embree; their "
                "build time is extraction + triangle BVH, and they have no active cells (BVH bytes are in renders.csv). "
                "Primary rays of both geometries go in 16-ray packets (4x4 pixel blocks; `rtcIntersect16` where Embree's 16-wide traversal is native, "
                f"else two `rtcIntersect8`: {', '.join(sorted({str(r.get('packet_lanes', '?')) for r in rows if r['accel'] == 'embree'}))} lanes per call here, `packet_lanes` in the stats; the meshes with "
                "Embree's coherent flag, docs/renderer.md); the root "
                f"finder's kernels ran with {', '.join(isas)} (`root_isa` in the stats, chosen at start-up: the float first "
                "pass's kernel, and the 16-lane callback's clip and shell test, in AVX-512 for avx512; the double contraction, "
                "refinement and four-lane tests in AVX2 for avx2 and avx512), and the cells' callbacks with everything they "
                f"run compiled for {', '.join(targets)} (`callback_target`: avx512 where the CPU has x86-64-v4, avx2 where it has x86-64-v3, else baseline; "
                "docs/renderer.md, \"Kernels per target\").", ""]

    # 2. Headline ratios, each from rows of this run.
    def pick(dataset, geometry, accel, threads):
        for r in rows:
            if (r["dataset"], r["geometry"], r["accel"], r["threads"]) == (dataset, geometry, accel, threads):
                return r
        return None

    t = max(thread_counts)
    # The throughput ratio is issue 14's target, at its image size (1024^2) also in --quick: one
    # render per geometry is too few on a shared machine (a 512^2 frame takes 20-50 ms), so it
    # comes from alternated rounds of both, each round's ratio, and their median.
    throughput_rounds, throughput_size = 5, 1024
    throughput_image = os.path.join(OUT, "tmp", "throughput_render.png")
    throughput = {}
    for name, scene, volume, iso in sets:
        imp, mesh = [], []
        for _ in range(throughput_rounds):
            imp.append(render_fresh(scene, volume, iso, throughput_size, t, throughput_image, "embree", "implicit",
                                    ("--bvh-quality", "medium"))["rays_per_s"])
            mesh.append(render_fresh(scene, volume, iso, throughput_size, t, throughput_image, "embree",
                                     "mesh")["rays_per_s"])
        per_round = [a / b for a, b in zip(imp, mesh)]
        throughput[name] = {"implicit_rays_per_s": float(np.median(imp)), "mesh_rays_per_s": float(np.median(mesh)),
                            "ratio": float(np.median(per_round)), "ratio_min": min(per_round),
                            "ratio_max": max(per_round)}
        print(f"bench: throughput {name}: {throughput[name]['ratio']:.2f}", file=sys.stderr)
    summary += ["## Headline ratios (same run, %d threads)" % t, "",
                f"Implicit / mesh render throughput at {throughput_size}x{throughput_size} (issue 14's target >= 0.6): "
                f"{throughput_rounds} alternated rounds of an implicit render (embree, BVH quality medium) and a "
                "mesh render (marching-cubes triangles, embree), the median of each round's ratio (range in "
                "brackets) and the median rays per second; the other columns come from the render matrix above.", "",
                "| dataset | implicit/mesh render throughput | implicit Mrays/s | mesh Mrays/s | mesh/implicit time-to-image after an iso change | embree/dda speed | embree/march speed |",
                "|---|---:|---:|---:|---:|---:|---:|"]
    ratios = []
    for name, *_ in sets:
        e, m, d, ma = (pick(name, "implicit", "embree", t), pick(name, "mesh", "embree", t),
                       pick(name, "implicit", "dda", t), pick(name, "implicit", "march", t))
        tp = throughput[name]
        ratio = {"dataset": name,
                 "implicit_over_mesh_throughput": tp["ratio"],
                 "implicit_over_mesh_throughput_min": tp["ratio_min"],
                 "implicit_over_mesh_throughput_max": tp["ratio_max"],
                 "implicit_mrays_per_s": tp["implicit_rays_per_s"] / 1e6,
                 "mesh_mrays_per_s": tp["mesh_rays_per_s"] / 1e6,
                 "mesh_over_implicit_time_to_image": m["time_to_image_s"] / e["time_to_image_s"],
                 "embree_over_dda_speed": d["render_s"] / e["render_s"],
                 "embree_over_march_speed": ma["render_s"] / e["render_s"]}
        ratios.append(ratio)
        summary.append(f"| {name} | {ratio['implicit_over_mesh_throughput']:.2f} "
                       f"({ratio['implicit_over_mesh_throughput_min']:.2f}-{ratio['implicit_over_mesh_throughput_max']:.2f}) | "
                       f"{ratio['implicit_mrays_per_s']:.2f} | {ratio['mesh_mrays_per_s']:.2f} | "
                       f"{ratio['mesh_over_implicit_time_to_image']:.2f} | {ratio['embree_over_dda_speed']:.2f} | "
                       f"{ratio['embree_over_march_speed']:.2f} |")
    write_csv(os.path.join(OUT, "ratios.csv"), ratios)
    summary += ["", "Time-to-image after an isovalue change is the implicit path's active-cell selection + BVH "
                "build + render (the field and per-cell bounds are reused); the mesh path's is extraction + "
                "triangle BVH + render.", ""]

    # 3. Accuracy of march against the certified embree hits (depth AOV, same camera).
    name, scene, volume, iso = sets[0] if quick else sets[1]
    acc = []
    _, exr_e = render(scene, volume, iso, 512, t, "embree", out_ext="exr")
    de = depth_of(exr_e)
    for accel in ["march", "dda"]:
        _, exr = render(scene, volume, iso, 512, t, accel, out_ext="exr")
        da = depth_of(exr)
        both = np.isfinite(de) & np.isfinite(da)
        mismatch = float(np.mean(np.isfinite(de) != np.isfinite(da)))
        diff = np.abs(de[both] - da[both])
        acc.append({"dataset": name, "accel": accel, "mismatch_fraction": mismatch,
                    "depth_diff_mean": float(diff.mean()) if diff.size else 0.0,
                    "depth_diff_max": float(diff.max()) if diff.size else 0.0})
    write_csv(os.path.join(OUT, "accuracy.csv"), acc)
    summary += [f"## Accuracy against the certified embree hits ({name}, 512x512)", "",
                "| accel | hit/miss mismatch fraction | mean depth diff | max depth diff |", "|---|---:|---:|---:|"]
    for a in acc:
        summary.append(f"| {a['accel']} | {a['mismatch_fraction']:.2e} | {a['depth_diff_mean']:.2e} | {a['depth_diff_max']:.2e} |")
    summary.append("")

    # 4. Scaling with volume size and image size (the ml datasets' scene, so that renders the
    # matrix already made are reused).
    ml_scene = sets[0][1]
    vol_rows = []
    for n in ([64, 128, 256] if quick else [64, 128, 256, 512]):
        stats, _ = render(ml_scene, generated(n), 0.5, 512, t)
        vol_rows.append({"size": n, "voxels": n ** 3, **stats})
    write_csv(os.path.join(OUT, "scaling_volume.csv"), vol_rows)
    img_rows = []
    base = generated(64 if quick else 256)
    for s in ([256, 512] if quick else [256, 512, 1024, 2048]):
        stats, _ = render(ml_scene, base, 0.5, s, t)
        img_rows.append({"image": s, "pixels": s * s, **stats})
    write_csv(os.path.join(OUT, "scaling_image.csv"), img_rows)
    summary += ["## Scaling", "",
                "| volume N^3 | setup s | load s | prefilter s | bounds s | build s | render s | total s | active cells | BVH MiB | peak RSS MiB |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in vol_rows:
        summary.append(f"| {r['size']} | {r['setup_s']:.3f} | {r['load_s']:.3f} | {r['prefilter_s']:.3f} | "
                       f"{r['bounds_s']:.3f} | {r['build_s']:.3f} | {r['render_s']:.3f} | {r['total_s']:.3f} | "
                       f"{r['active_cells']} | {r['bvh_bytes'] / 2**20:.1f} | {r['peak_rss_bytes'] / 2**20:.0f} |")
    summary += ["", "| image | render s | Mrays/s |", "|---:|---:|---:|"]
    for r in img_rows:
        summary.append(f"| {r['image']}^2 | {r['render_s']:.3f} | {r['rays_per_s'] / 1e6:.2f} |")
    def slope(xs, ys):
        lx, ly = np.log(xs), np.log(ys)
        return float(np.polyfit(lx, ly, 1)[0])
    ns = [r["size"] for r in vol_rows]
    vslope = lambda key: slope(ns, [max(key(r), 1e-6) for r in vol_rows])
    summary += ["", f"Log-log slopes vs N ({', '.join(map(str, ns))}; Marschner-Lobb at 512^2): "
                f"active cells {vslope(lambda r: r['active_cells']):.2f} (a surface grows as N^2); "
                f"setup (load + prefilter + bounds + first build, `setup_s`) {vslope(lambda r: r['setup_s']):.2f} "
                f"(issue 13: about 2, the surface, not 3, the volume); bounds + build {vslope(lambda r: r['bounds_s'] + r['build_s']):.2f}; "
                f"load + prefilter {vslope(lambda r: r['load_s'] + r['prefilter_s']):.2f} (a pass over the volume: 3); "
                f"total {vslope(lambda r: r['total_s']):.2f}; build {vslope(lambda r: r['build_s']):.2f}; "
                f"peak RSS {vslope(lambda r: r['peak_rss_bytes']):.2f}; "
                f"render time vs pixels: {slope([r['pixels'] for r in img_rows], [max(r['render_s'],1e-6) for r in img_rows]):.2f}.", ""]

    # 5. Large volumes (issue 13) and the VTK peers (issues 13 and 14).
    large_ct_section(quick, t, summary)
    mesh_peer_section(quick, t, summary)
    mpi_section(quick, summary)
    if not quick:
        large_ml_section(t, summary)

    # 6. Micro-benchmarks.
    micro = []
    if os.path.exists(BENCH):
        cmd = [BENCH, "--benchmark_format=json", f"--benchmark_min_time={0.05 if quick else 0.5}"]
        if quick:
            cmd.append("--benchmark_filter=-(512|1024)")
        proc, _ = run(cmd)
        data = json.loads(proc.stdout)
        for b in data["benchmarks"]:
            row = {"name": b["name"], "real_time": b["real_time"], "time_unit": b["time_unit"]}
            for k in ("items_per_second", "bytes_per_second"):
                if k in b:
                    row[k] = b[k]
            micro.append(row)
        write_csv(os.path.join(OUT, "micro.csv"), micro)
        summary += ["## Micro-benchmarks (Google Benchmark)", "", "| benchmark | time | items/s |", "|---|---:|---:|"]
        for m in micro:
            ips = f"{m['items_per_second'] / 1e6:.2f} M" if "items_per_second" in m else ""
            summary.append(f"| {m['name']} | {m['real_time']:.3g} {m['time_unit']} | {ips} |")
        summary.append("")

    # 7. Plots.
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        axes[0].loglog([r["size"] for r in vol_rows], [r["build_s"] for r in vol_rows], "o-", label="build s")
        axes[0].loglog([r["size"] for r in vol_rows], [r["render_s"] for r in vol_rows], "s-", label="render s")
        axes[0].loglog([r["size"] for r in vol_rows], [r["setup_s"] for r in vol_rows], "^-", label="setup s")
        axes[0].set_xlabel("volume N (N^3 voxels)"); axes[0].legend(); axes[0].set_title("Marschner-Lobb, 512^2")
        axes[1].loglog([r["pixels"] for r in img_rows], [r["render_s"] for r in img_rows], "o-")
        axes[1].set_xlabel("pixels"); axes[1].set_ylabel("render s"); axes[1].set_title("image size")
        fig.tight_layout(); fig.savefig(os.path.join(OUT, "scaling.png"), dpi=100)
        fig, ax = plt.subplots(figsize=(10, 4))
        labels = [f"{r['dataset']}\n{r['geometry'][:4]}/{r['accel']}/{r['threads']}t" for r in rows]
        ax.bar(range(len(rows)), [r["rays_per_s"] / 1e6 for r in rows])
        ax.set_xticks(range(len(rows))); ax.set_xticklabels(labels, rotation=90, fontsize=6)
        ax.set_ylabel("Mrays/s"); fig.tight_layout(); fig.savefig(os.path.join(OUT, "throughput.png"), dpi=100)
        summary += ["Plots: `scaling.png`, `throughput.png`.", ""]
    except ImportError:
        summary += ["(matplotlib missing: no plots)", ""]

    with open(os.path.join(OUT, "summary.md"), "w") as f:
        f.write("\n".join(summary) + "\n")
    print("\n".join(summary))


if __name__ == "__main__":
    main()
