#!/usr/bin/python3
"""Benchmark driver behind scripts/bench.sh: runs `isospline render --stats` over a matrix of
configurations and isospline_bench (Google Benchmark), writes CSVs, a markdown summary with the
headline ratios (each measured in this run), and plots. Every figure comes from this run."""
import argparse
import csv
import json
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
EXE = os.path.join(ROOT, "build", "isospline")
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


def generated(size):
    path = os.path.join(OUT, "volumes", f"ml{size}.nrrd")
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        run([EXE, "generate", "marschner-lobb", "--size", str(size), "-o", path])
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


def render(scene, volume, iso, size, threads, accel="embree", geometry="implicit", out_ext="png",
           extra=()):
    """Renders once per distinct argument set: the matrix, accuracy and scaling sections ask for
    some of the same renders (ml64 at 512^2 up to four times in --quick); later asks reuse the
    first measurement and its image."""
    key = (scene, volume, iso, size, threads, accel, geometry, out_ext, tuple(extra))
    if key in _renders:
        return _renders[key]
    stats_path = os.path.join(OUT, "tmp_stats.json")
    # EXRs are read back after later renders: each keeps its own file; PNGs are not read.
    image = os.path.join(OUT, "tmp", f"render{len(_renders) if out_ext == 'exr' else ''}.{out_ext}")
    os.makedirs(os.path.dirname(image), exist_ok=True)
    cmd = [EXE, "render", scene, "--iso", str(iso), "--size", f"{size}x{size}", "--spp", "1",
           "--threads", str(threads), "--accel", accel, "--geometry", geometry,
           "--stats", stats_path, "--quiet", "-o", image, *extra]
    if volume:
        cmd += ["--volume", volume]
    _, wall = run(cmd)
    with open(stats_path) as f:
        stats = json.load(f)
    stats["wall_s"] = wall
    _renders[key] = (stats, image)
    return stats, image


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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="a subset that finishes in under 2 minutes")
    args = ap.parse_args()
    quick = args.quick
    os.makedirs(OUT, exist_ok=True)
    size = 512 if quick else 1024
    thread_counts = [2] if quick else [1, 2]
    accels = ["embree", "dda", "march"]
    summary = ["# Benchmark summary", "",
               f"Generated by `scripts/bench.sh{' --quick' if quick else ''}` on {time.strftime('%Y-%m-%d %H:%M')}, "
               f"{os.cpu_count()} cores, images {size}x{size}, 1 sample per pixel.", ""]

    # The dataset list writes a scene copy per dataset (a subprocess each): built once.
    sets = datasets(quick)

    # 1. Render matrix.
    rows = []
    for name, scene, volume, iso in sets:
        for threads in thread_counts:
            for accel in accels:
                stats, _ = render(scene, volume, iso, size, threads, accel)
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
    summary += ["", "Mesh rows: the surface drawn as marching-cubes triangles (refine 1) through Embree; their "
                "build time is extraction + triangle BVH, and they have no active cells (BVH bytes are in renders.csv).", ""]

    # 2. Headline ratios, each from rows of this run.
    def pick(dataset, geometry, accel, threads):
        for r in rows:
            if (r["dataset"], r["geometry"], r["accel"], r["threads"]) == (dataset, geometry, accel, threads):
                return r
        return None

    t = max(thread_counts)
    summary += ["## Headline ratios (same run, %d threads)" % t, "",
                "| dataset | implicit/mesh render throughput | mesh/implicit time-to-image after an iso change | embree/dda speed | embree/march speed |",
                "|---|---:|---:|---:|---:|"]
    ratios = []
    for name, *_ in sets:
        e, m, d, ma = (pick(name, "implicit", "embree", t), pick(name, "mesh", "embree", t),
                       pick(name, "implicit", "dda", t), pick(name, "implicit", "march", t))
        ratio = {"dataset": name,
                 "implicit_over_mesh_throughput": e["rays_per_s"] / m["rays_per_s"],
                 "mesh_over_implicit_time_to_image": m["time_to_image_s"] / e["time_to_image_s"],
                 "embree_over_dda_speed": d["render_s"] / e["render_s"],
                 "embree_over_march_speed": ma["render_s"] / e["render_s"]}
        ratios.append(ratio)
        summary.append(f"| {name} | {ratio['implicit_over_mesh_throughput']:.2f} | "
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
    for n in ([64, 128] if quick else [64, 128, 256, 512]):
        stats, _ = render(ml_scene, generated(n), 0.5, 512, t)
        vol_rows.append({"size": n, "voxels": n ** 3, **stats})
    write_csv(os.path.join(OUT, "scaling_volume.csv"), vol_rows)
    img_rows = []
    base = generated(64 if quick else 256)
    for s in ([256, 512] if quick else [256, 512, 1024, 2048]):
        stats, _ = render(ml_scene, base, 0.5, s, t)
        img_rows.append({"image": s, "pixels": s * s, **stats})
    write_csv(os.path.join(OUT, "scaling_image.csv"), img_rows)
    summary += ["## Scaling", "", "| volume N^3 | build s | render s | active cells | BVH MiB | peak RSS MiB |",
                "|---:|---:|---:|---:|---:|---:|"]
    for r in vol_rows:
        summary.append(f"| {r['size']} | {r['build_s']:.3f} | {r['render_s']:.3f} | {r['active_cells']} | "
                       f"{r['bvh_bytes'] / 2**20:.1f} | {r['peak_rss_bytes'] / 2**20:.0f} |")
    summary += ["", "| image | render s | Mrays/s |", "|---:|---:|---:|"]
    for r in img_rows:
        summary.append(f"| {r['image']}^2 | {r['render_s']:.3f} | {r['rays_per_s'] / 1e6:.2f} |")
    def slope(xs, ys):
        lx, ly = np.log(xs), np.log(ys)
        return float(np.polyfit(lx, ly, 1)[0])
    summary += ["", f"Log-log slopes: active cells vs N: {slope([r['size'] for r in vol_rows], [max(r['active_cells'],1) for r in vol_rows]):.2f} "
                f"(a surface grows as N^2); build time vs N: {slope([r['size'] for r in vol_rows], [max(r['build_s'],1e-6) for r in vol_rows]):.2f}; "
                f"peak RSS vs N: {slope([r['size'] for r in vol_rows], [r['peak_rss_bytes'] for r in vol_rows]):.2f}; "
                f"render time vs pixels: {slope([r['pixels'] for r in img_rows], [max(r['render_s'],1e-6) for r in img_rows]):.2f}.", ""]

    # 5. Micro-benchmarks.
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

    # 6. Plots.
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        axes[0].loglog([r["size"] for r in vol_rows], [r["build_s"] for r in vol_rows], "o-", label="build s")
        axes[0].loglog([r["size"] for r in vol_rows], [r["render_s"] for r in vol_rows], "s-", label="render s")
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
