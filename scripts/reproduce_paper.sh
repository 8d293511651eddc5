#!/usr/bin/env bash
# Reproduces Fig. 6 of "Gradient of B-splines in Volume Rendering": Marschner-Lobb 64^3, iso 0.5,
# rows approximation / interpolation spline, columns cd / icd / analytic normals, one camera (from
# above at an angle), composed into a labelled figure with a zoomed crop of the same region beside
# each panel; the same on a noisy volume (sigma 0.02).
# Measures, at the rendered hit points, the normal's angle to the exact gradient and the value
# error of the hit against the exact function, for every reconstruction x normal mode (trilinear
# too). Outputs (generated, never typed): results/paper/{fig6.png,fig6_noisy.png,table.md,table.csv}.
#
# usage: scripts/reproduce_paper.sh [--size N]   (image N x N, default 512)
set -euo pipefail
cd "$(dirname "$0")/.."
size=512
while [ $# -gt 0 ]; do
  case "$1" in
    --size) size=$2; shift 2 ;;
    *) echo "usage: $0 [--size N]" >&2; exit 2 ;;
  esac
done

scripts/setup.sh
scripts/build.sh
exe=build/isospline
py=/usr/bin/python3
out=results/paper
mkdir -p "$out/renders"
n=64  # the paper's Marschner-Lobb volume size (voxel spacing 2 / (n - 1))

"$exe" generate marschner-lobb --size $n -o "$out/ml64_clean.nrrd"
"$exe" generate marschner-lobb --size $n --noise 0.02 --seed 7 -o "$out/ml64_noisy.nrrd"

runs=()
for volume in clean noisy; do
  for reconstruction in bspline-approx bspline-interp trilinear; do
    for normals in cd icd analytic; do
      name="${volume}_${reconstruction}_${normals}"
      # The figure's scene with this cell's reconstruction and normals, 1 sample per pixel so the
      # measured AOVs are the pixel-centre hits, and every AOV in the EXR.
      cat > "$out/renders/$name.json" <<JSON
{
  "volume": {"path": "../ml64_${volume}.nrrd"},
  "reconstruction": "${reconstruction}",
  "normals": "${normals}",
  "surfaces": [{"iso": 0.5, "color": [0.85, 0.85, 0.85]}],
  "camera": {"type": "auto", "azimuth": 20, "elevation": 50, "zoom": 1.1},
  "lights": [{"type": "headlight", "intensity": 0.6},
             {"type": "directional", "direction": [-0.4, 0.6, -1], "intensity": 0.6}],
  "image": {"width": ${size}, "height": ${size}, "samples_per_pixel": 1},
  "output": {"path": "${name}.exr", "aovs": ["depth", "normal", "position", "cell"]}
}
JSON
      "$exe" render "$out/renders/$name.json" -o "$out/renders/$name.exr" --quiet
      oiiotool "$out/renders/$name.exr" --ch R,G,B --colorconvert linear sRGB -d uint8 \
        -o "$out/renders/$name.png"
      runs+=("$volume:$reconstruction:$normals:$out/renders/$name.exr")
    done
  done
done

"$py" scripts/paper_metrics.py "$out" --volume-size $n "${runs[@]}"
# The zoomed square beside each panel: 96 x 96 pixels of a 512 x 512 render on the front-left
# crests, where cd's alias rings run across the waves (scaled with --size), enlarged 3x.
zoom="$((112 * size / 512)),$((232 * size / 512)),$((96 * size / 512)),3"
for volume in clean noisy; do
  suffix=""; [ "$volume" = noisy ] && suffix="_noisy"
  title="Marschner-Lobb 64^3, iso 0.5 ($volume)"
  [ "$volume" = noisy ] && title="Marschner-Lobb 64^3 + Gaussian noise sigma 0.02, iso 0.5"
  "$py" scripts/paper_metrics.py --figure --zoom "$zoom" "$out/fig6$suffix.png" "$title" 3 \
    "approximation,interpolation" "cd,icd,analytic" \
    "$out/renders/${volume}_bspline-approx_cd.png" "$out/renders/${volume}_bspline-approx_icd.png" \
    "$out/renders/${volume}_bspline-approx_analytic.png" "$out/renders/${volume}_bspline-interp_cd.png" \
    "$out/renders/${volume}_bspline-interp_icd.png" "$out/renders/${volume}_bspline-interp_analytic.png"
done
echo "reproduce_paper: wrote $out/fig6.png $out/fig6_noisy.png $out/table.md $out/table.csv"
