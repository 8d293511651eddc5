#!/usr/bin/python3
"""Notebook-style example of the isospline Python module (issue 16).

Loads a CT with nibabel (or, without it, with the library's own reader), renders skin and bone,
and measures marching-cubes meshes of the bone against the exact spline surface found by
first_hits. Run from the repository after scripts/build.sh:

    PYTHONPATH=build/python /usr/bin/python3 scripts/examples/ct_skin_bone.py [CT.nii.gz] [-o OUT_DIR]

Default CT: ../shared/data/totalsegmentator-example-ct/example_ct.nii.gz (skin -500 HU, bone
300 HU); pass --skin/--bone for other data. Images go to out/examples/.
"""
import argparse
import pathlib
import time

import numpy as np

import isospline

ROOT = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_CT = ROOT.parent / "shared" / "data" / "totalsegmentator-example-ct" / "example_ct.nii.gz"


# %% Load the CT as a numpy array [z, y, x] with its LPS geometry.
def load_ct(path):
    try:
        import nibabel
    except ImportError:
        print("nibabel not installed: reading with isospline.load")
        return isospline.load(path)
    if not str(path).endswith((".nii", ".nii.gz")):
        return isospline.load(path)
    image = nibabel.load(str(path))
    # nibabel gives [x, y, z] in RAS; isospline wants [z, y, x] (C order) in LPS. get_fdata's
    # array is Fortran-ordered, so its transpose is C-contiguous float32: handed over without a copy.
    samples = image.get_fdata(dtype=np.float32).T
    lps = np.diag([-1.0, -1.0, 1.0, 1.0]) @ image.affine
    spacing = np.linalg.norm(lps[:3, :3], axis=0)
    return isospline.Volume(samples, spacing=spacing, origin=lps[:3, 3], direction=lps[:3, :3] / spacing)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("ct", nargs="?", default=str(DEFAULT_CT))
    parser.add_argument("--skin", type=float, default=-500.0)
    parser.add_argument("--bone", type=float, default=300.0)
    parser.add_argument("--size", type=int, default=384)
    parser.add_argument("-o", "--output", default=str(ROOT / "out" / "examples"))
    args = parser.parse_args()
    out = pathlib.Path(args.output)

    volume = load_ct(args.ct)
    print(f"{args.ct}: {volume.shape[::-1]} voxels (x, y, z), spacing {np.round(volume.spacing, 3)}, "
          f"values {volume.range[0]:.0f} .. {volume.range[1]:.0f}")
    reference = isospline.load(args.ct)  # the library's own reader agrees on the geometry
    np.testing.assert_allclose(volume.world_from_index, reference.world_from_index, atol=1e-3)

    # %% Render translucent skin over bone; the Renderer keeps the field for the next frames.
    renderer = isospline.Renderer(
        volume=volume,
        surfaces=[{"iso": args.skin, "color": [0.95, 0.75, 0.62], "opacity": 0.35},
                  {"iso": args.bone, "color": [0.95, 0.93, 0.85]}],
        camera={"type": "auto", "azimuth": 200, "elevation": 10},
        width=args.size, height=args.size)
    image = renderer.render()
    isospline.write_image(image, out / "skin_bone.png")
    print(f"skin over bone: {out / 'skin_bone.png'} ({image['stats']['render_s']:.2f} s, "
          f"{image['stats']['active_cells']} active cells)")
    bone = renderer.render(surfaces=[{"iso": args.bone, "color": [0.95, 0.93, 0.85]}],
                           camera={"azimuth": 120})
    isospline.write_image(bone, out / "bone.png")
    print(f"bone alone, turned: {out / 'bone.png'}")

    # %% Marching cubes of the bone against the exact spline surface.
    field = isospline.Field(volume)  # bspline-interp, mirror: what the renderer traces
    print(f"\nbone {args.bone:g}: distance from mesh vertices to the exact surface along the vertex normal (mm)")
    print(f"{'mesh':>16} {'triangles':>10} {'closed':>7} {'mean':>8} {'rms':>8} {'p95':>8} {'max':>8}")
    for refine, snap in [(1, False), (2, False), (4, False), (1, True)]:
        start = time.perf_counter()
        vertices, faces, normals = isospline.mesh(field, args.bone, refine=refine, snap=snap)
        report = isospline.mesh_report((vertices, faces))
        # The nearest exact root along the vertex normal, either way from the vertex.
        outward = isospline.first_hits(field, vertices, normals, args.bone)["t"]
        inward = isospline.first_hits(field, vertices, -normals, args.bone)["t"]
        error = np.minimum(outward, inward)
        error = error[np.isfinite(error)]
        name = f"refine {refine}" + (", snapped" if snap else "")
        print(f"{name:>16} {len(faces):>10} {str(report['closed']):>7} {error.mean():8.4f} "
              f"{np.sqrt(np.mean(error ** 2)):8.4f} {np.percentile(error, 95):8.4f} {error.max():8.4f}"
              f"   ({time.perf_counter() - start:.2f} s)")

    # %% The same in image space: the mesh's depth against the implicit surface's depth.
    implicit = renderer.render(surfaces=[{"iso": args.bone}], width=256, height=256)
    meshed = renderer.render(surfaces=[{"iso": args.bone, "geometry": "mesh"}], mesh={"refine": 1},
                             width=256, height=256)
    both = np.isfinite(implicit["depth"]) & np.isfinite(meshed["depth"])
    diff = np.abs(implicit["depth"][both] - meshed["depth"][both])
    print(f"\nimage space, refine 1: depth differences over {both.sum()} pixels: median {np.median(diff):.4f} mm, "
          f"{np.mean(diff < 1.0):.1%} under 1 mm (the rest: silhouettes, where the mesh and the surface part)")


if __name__ == "__main__":
    main()
