#!/usr/bin/python3
"""Measures what Fig. 6 of "Gradient of B-splines in Volume Rendering" shows, at the rendered hit
points: the angle between each pixel's shading normal and the exact Marschner-Lobb gradient, and
the value error of the hit point against the exact function. Reads the EXR AOVs `position.*` and
`normal.*` that `isospline render` writes; writes a markdown table and a CSV; composes labelled
figures with OpenImageIO.

usage: paper_metrics.py OUT_DIR --volume-size N RUN [RUN ...]   where RUN = volume_label:reconstruction:normals:EXR
       (N: the Marschner-Lobb volume size, for the voxel spacing 2 / (N - 1))
       paper_metrics.py --figure [--zoom X,Y,SIZE,FACTOR] OUT.png TITLE COLS ROW_LABELS COL_LABELS PNG [PNG ...]
       (--zoom: the SIZE x SIZE square at X,Y of each render, enlarged FACTOR times beside its panel)
"""
import csv
import math
import sys

import numpy as np
import OpenImageIO as oiio

ALPHA = 0.25
F_M = 6.0
FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"


def ml_value(x, y, z):
    """rho = (1 - sin(pi z/2) + alpha (1 + cos(2 pi fM cos(pi r/2)))) / (2 (1 + alpha)).

    docs/conventions.md, "Marschner-Lobb".
    """
    r = np.sqrt(x * x + y * y)
    rho_r = np.cos(2 * math.pi * F_M * np.cos(math.pi * r / 2))
    return (1 - np.sin(math.pi * z / 2) + ALPHA * (1 + rho_r)) / (2 * (1 + ALPHA))


def ml_gradient(x, y, z):
    """Exact gradient of ml_value (chain rule through r = |(x, y)|)."""
    r = np.sqrt(x * x + y * y)
    k = 1.0 / (2 * (1 + ALPHA))
    # d rho_r / dr = sin(2 pi fM cos(pi r/2)) * 2 pi fM * sin(pi r/2) * pi/2
    drho_dr = np.sin(2 * math.pi * F_M * np.cos(math.pi * r / 2)) * 2 * math.pi * F_M \
        * np.sin(math.pi * r / 2) * (math.pi / 2)
    safe_r = np.where(r > 0, r, 1.0)
    gx = k * ALPHA * drho_dr * np.where(r > 0, x / safe_r, 0.0)
    gy = k * ALPHA * drho_dr * np.where(r > 0, y / safe_r, 0.0)
    gz = k * (-(math.pi / 2) * np.cos(math.pi * z / 2))
    return np.stack([gx, gy, gz], axis=-1)


def read_channels(path, names):
    image = oiio.ImageBuf(path)
    if image.has_error:
        sys.exit(f"paper_metrics: error: {path}: {image.geterror()}")
    spec = image.spec()
    pixels = image.get_pixels(oiio.FLOAT)
    out = []
    for name in names:
        index = spec.channelindex(name)
        if index < 0:
            sys.exit(f"paper_metrics: error: {path}: no channel {name}")
        out.append(pixels[:, :, index])
    return out


def measure(path, volume_size):
    px, py, pz, nx, ny, nz, depth = read_channels(
        path, ["position.x", "position.y", "position.z", "normal.x", "normal.y", "normal.z", "depth"])
    hit = np.isfinite(depth)
    p = np.stack([px[hit], py[hit], pz[hit]], axis=-1).astype(np.float64)
    n = np.stack([nx[hit], ny[hit], nz[hit]], axis=-1).astype(np.float64)
    g = ml_gradient(p[:, 0], p[:, 1], p[:, 2])
    # Shading normals face the viewer, so the sign of the exact normal is free: compare |cos|.
    cos = np.abs(np.sum(n * g, axis=1)) / (np.linalg.norm(n, axis=1) * np.linalg.norm(g, axis=1))
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    value_error = np.abs(ml_value(p[:, 0], p[:, 1], p[:, 2]) - 0.5)
    # Hits within two voxels of a domain face ([-1, 1]^3) see the mirror boundary bend the
    # reconstruction; the interior columns leave them out, and the outliers (> 30 degrees) are
    # reported with their median distance to a face, in voxels.
    voxel = 2 / (volume_size - 1)
    face_distance = (1 - np.max(np.abs(p), axis=1)) / voxel
    interior = face_distance > 2
    outliers = angle > 30
    return {
        "hits": int(hit.sum()),
        "mean_deg": float(angle.mean()), "rms_deg": float(np.sqrt((angle ** 2).mean())),
        "p95_deg": float(np.percentile(angle, 95)), "max_deg": float(angle.max()),
        "value_err_mean": float(value_error.mean()), "value_err_max": float(value_error.max()),
        "interior_mean_deg": float(angle[interior].mean()),
        "interior_p95_deg": float(np.percentile(angle[interior], 95)),
        "interior_max_deg": float(angle[interior].max()),
        "outliers_over_30_deg": int(outliers.sum()),
        "outlier_median_face_voxels": float(np.median(face_distance[outliers])) if outliers.any() else float("nan"),
    }


def write_tables(out_dir, volume_size, runs):
    rows = []
    for run in runs:
        volume, reconstruction, normals, path = run.split(":", 3)
        row = {"volume": volume, "reconstruction": reconstruction, "normals": normals}
        row.update(measure(path, volume_size))
        rows.append(row)
    fields = list(rows[0].keys())
    with open(f"{out_dir}/table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    with open(f"{out_dir}/table.md", "w") as f:
        f.write("| volume | reconstruction | normals | hit pixels | mean deg | RMS deg | p95 deg "
                "| max deg | interior mean deg | interior p95 deg | interior max deg | mean abs(f-0.5) "
                "| max abs(f-0.5) | hits > 30 deg | their median voxels from a face |\n")
        f.write("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
        for r in rows:
            f.write(f"| {r['volume']} | {r['reconstruction']} | {r['normals']} | {r['hits']} "
                    f"| {r['mean_deg']:.2f} | {r['rms_deg']:.2f} | {r['p95_deg']:.2f} "
                    f"| {r['max_deg']:.2f} | {r['interior_mean_deg']:.2f} | {r['interior_p95_deg']:.2f} "
                    f"| {r['interior_max_deg']:.2f} | {r['value_err_mean']:.2e} | {r['value_err_max']:.2e} "
                    f"| {r['outliers_over_30_deg']} | {r['outlier_median_face_voxels']:.2f} |\n")
    print(open(f"{out_dir}/table.md").read())


def compose_figure(out_path, title, cols, row_labels, col_labels, images, zoom=None, panel=288):
    """A grid of the PNGs with row and column labels, drawn with OpenImageIO's text renderer.

    Each render is scaled to `panel` pixels wide. With zoom = (x, y, size, factor), the square
    [x, x + size) x [y, y + size) of every render (in its own pixels) is enlarged `factor` times by
    nearest-neighbour and placed beside its panel, and the panel outlines that square: the same
    region in every cell, so the normals' differences (the alias rings of cd on the crests) can be
    compared pixel by pixel.
    """
    tiles = [oiio.ImageBufAlgo.channels(oiio.ImageBuf(p), (0, 1, 2)) for p in images]
    w0, h0 = tiles[0].spec().width, tiles[0].spec().height
    scale = panel / w0
    w, h = panel, round(h0 * scale)
    crop = zoom[2] * zoom[3] if zoom else 0
    gap, pad = (6 if zoom else 0), 14
    cell_w = w + gap + crop
    cell_h = max(h, crop)
    rows = (len(tiles) + cols - 1) // cols
    left, top = 150, 70
    width = left + cols * (cell_w + pad)
    height = top + rows * (cell_h + pad) + 10
    canvas = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.FLOAT))
    oiio.ImageBufAlgo.fill(canvas, (1.0, 1.0, 1.0))
    red = (0.85, 0.1, 0.1)
    for index, tile in enumerate(tiles):
        r, c = divmod(index, cols)
        x, y = left + c * (cell_w + pad), top + r * (cell_h + pad)
        small = oiio.ImageBufAlgo.resize(tile, roi=oiio.ROI(0, w, 0, h, 0, 1, 0, 3))
        if zoom:
            zx, zy, size, factor = zoom
            region = oiio.ImageBufAlgo.cut(tile, oiio.ROI(zx, zx + size, zy, zy + size))
            big = oiio.ImageBufAlgo.resample(region, interpolate=False,
                                             roi=oiio.ROI(0, crop, 0, crop, 0, 1, 0, 3))
            oiio.ImageBufAlgo.paste(canvas, x + w + gap, y, 0, 0, big)
            bx0, by0 = round(zx * scale), round(zy * scale)
            bx1, by1 = round((zx + size) * scale) - 1, round((zy + size) * scale) - 1
            oiio.ImageBufAlgo.render_box(small, bx0, by0, bx1, by1, red)
        oiio.ImageBufAlgo.paste(canvas, x, y, 0, 0, small)
    black = (0.0, 0.0, 0.0)
    oiio.ImageBufAlgo.render_text(canvas, 10, 28, title, 24, FONT, black)
    for c, label in enumerate(col_labels.split(",")):
        x = left + c * (cell_w + pad)
        oiio.ImageBufAlgo.render_text(canvas, x + 4, top - 10, label, 20, FONT, black)
        if zoom:
            oiio.ImageBufAlgo.render_text(canvas, x + w + gap + 4, top - 10,
                                          f"{label}: red square, {zoom[3]}x", 16, FONT, black)
    for r, label in enumerate(row_labels.split(",")):
        oiio.ImageBufAlgo.render_text(canvas, 10, top + r * (cell_h + pad) + cell_h // 2, label, 18,
                                      FONT, black)
    if not canvas.write(out_path):
        sys.exit(f"paper_metrics: error: {out_path}: {canvas.geterror()}")
    print(f"paper_metrics: wrote {out_path}")


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "--figure":
        args = sys.argv[2:]
        zoom = None
        if args[0] == "--zoom":
            zoom = tuple(int(v) for v in args[1].split(","))
            args = args[2:]
        out, title, cols, row_labels, col_labels = args[:5]
        compose_figure(out, title, int(cols), row_labels, col_labels, args[5:], zoom)
    elif len(sys.argv) >= 5 and sys.argv[2] == "--volume-size":
        write_tables(sys.argv[1], int(sys.argv[3]), sys.argv[4:])
    else:
        sys.exit(__doc__)
