#!/usr/bin/python3
"""Makes the benchmarks' "large CT": the TotalSegmentator abdomen CT of ../shared/data (122 x 101 x
112 int32, 3 mm) resampled with SciPy (scipy.ndimage.zoom, order 1) to 512 x 512 x 896 int16 over
the same field of view (0.72 x 0.59 x 0.37 mm, about 0.5 mm), written as an attached raw NRRD in
LPS with the scan's geometry. Deterministic: the same input gives the same bytes, so every bench
run measures the same volume. Usage: make_large_ct.py OUT.nrrd (skips the work when OUT exists
and records the same recipe)."""
import gzip
import os
import struct
import sys

import numpy as np
import scipy.ndimage

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
SOURCE = os.path.join(ROOT, "..", "shared", "data", "totalsegmentator-example-ct", "example_ct.nii.gz")
TARGET_DIMS = (512, 512, 896)  # x, y, z
RECIPE = f"# isospline large CT: {os.path.basename(SOURCE)} zoomed to {TARGET_DIMS} (order 1)"


def read_nifti1(path):
    """Minimal NIfTI-1 reader for this one file (int32, sform, no scaling): samples [z, y, x]
    and the RAS affine."""
    with gzip.open(path, "rb") as f:
        data = f.read()
    if struct.unpack("<i", data[:4])[0] != 348:
        raise SystemExit(f"{path}: not a little-endian NIfTI-1 file")
    dim = struct.unpack("<8h", data[40:56])
    datatype = struct.unpack("<h", data[70:72])[0]
    vox_offset = int(struct.unpack("<f", data[108:112])[0])
    srow = np.array(struct.unpack("<12f", data[280:328]), dtype=np.float64).reshape(3, 4)
    nx, ny, nz = dim[1], dim[2], dim[3]
    dtype = {4: "<i2", 8: "<i4", 16: "<f4"}[datatype]
    samples = np.frombuffer(data, dtype=dtype, count=nx * ny * nz, offset=vox_offset).reshape(nz, ny, nx)
    return samples, srow


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    out = sys.argv[1]
    if os.path.exists(out):
        with open(out, "rb") as f:
            if RECIPE.encode() in f.read(4096):
                print(f"make_large_ct: {out} exists")
                return
    if not os.path.exists(SOURCE):
        raise SystemExit(f"make_large_ct: {SOURCE} is missing")
    samples, srow = read_nifti1(SOURCE)
    nz, ny, nx = samples.shape
    zoom = (TARGET_DIMS[2] / nz, TARGET_DIMS[1] / ny, TARGET_DIMS[0] / nx)
    # order 1: each output sample a trilinear blend of the scan's (no overshoot, so the HU range
    # and the bone/skin isovalues keep their meaning).
    resampled = scipy.ndimage.zoom(samples.astype(np.float32), zoom, order=1, output=np.float32)
    assert resampled.shape == (TARGET_DIMS[2], TARGET_DIMS[1], TARGET_DIMS[0]), resampled.shape
    voxels = np.clip(np.rint(resampled), -32768, 32767).astype("<i2")
    del resampled
    # zoom maps the first and last samples onto each other (grid_mode False): spacing scales by
    # (n_in - 1) / (n_out - 1) along each index axis.
    ras_axes = srow[:, :3]
    scale = [(n_in - 1) / (n_out - 1) for n_in, n_out in zip((nx, ny, nz), TARGET_DIMS)]
    lps = np.diag([-1.0, -1.0, 1.0])
    directions = [lps @ (ras_axes[:, a] * scale[a]) for a in range(3)]
    origin = lps @ srow[:, 3]
    vec = lambda v: "(" + ",".join(f"{x:.9g}" for x in v) + ")"
    header = "\n".join([
        "NRRD0004", RECIPE, "type: short", "dimension: 3", "space: left-posterior-superior",
        f"sizes: {TARGET_DIMS[0]} {TARGET_DIMS[1]} {TARGET_DIMS[2]}",
        "space directions: " + " ".join(vec(d) for d in directions),
        f"space origin: {vec(origin)}", "endian: little", "encoding: raw", "", ""])
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = out + ".tmp"
    with open(tmp, "wb") as f:
        f.write(header.encode())
        f.write(voxels.tobytes())
    os.replace(tmp, out)
    print(f"make_large_ct: wrote {out} ({voxels.nbytes / 1e6:.0f} MB of samples)")


if __name__ == "__main__":
    main()
