#!/usr/bin/env bash
# Command-line contract (docs/conventions.md): help, version, usage errors exit 2, errors exit 1
# with `isospline: error:`. Usage: cli_test.sh PATH/TO/isospline
set -u
exe=$1
pass=0; fail=0
check() {  # check NAME EXPECTED_RC PATTERN -- command...
  local name=$1 want=$2 pattern=$3; shift 4
  local out rc
  out=$("$@" 2>&1); rc=$?
  if [ "$rc" -ne "$want" ]; then
    echo "FAIL $name: exit $rc, want $want"; echo "$out" | head -5; fail=$((fail+1)); return
  fi
  if [ -n "$pattern" ] && ! grep -qE -- "$pattern" <<<"$out"; then
    echo "FAIL $name: output lacks /$pattern/"; echo "$out" | head -5; fail=$((fail+1)); return
  fi
  pass=$((pass+1))
}
check help 0 "render" -- "$exe" --help
check version 0 "isospline [0-9]+\.[0-9]+" -- "$exe" --version
check no-subcommand 2 "" -- "$exe"
check unknown-subcommand 2 "" -- "$exe" nosuch
check unknown-option 2 "" -- "$exe" --nosuch
for sub in info generate convert probe render mesh compare; do
  check "help-$sub" 0 "$sub" -- "$exe" "$sub" --help
done
# Volume commands: generate -> info -> convert, and their errors.
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
check generate-sphere 0 "wrote" -- "$exe" generate sphere --size 9 --radius 0.5 -o "$tmp/s.nrrd"
check generate-ml-noise 0 "" -- "$exe" generate marschner-lobb --size 12 --noise 0.01 --seed 3 -o "$tmp/ml.nhdr"
check info-text 0 "dims: +9 x 9 x 9" -- "$exe" info "$tmp/s.nrrd"
check info-json 0 '"dims": \[' -- "$exe" info "$tmp/s.nrrd" --json
if [ -x /usr/bin/python3 ]; then
  check info-json-keys 0 "ok" -- bash -c "'$exe' info '$tmp/ml.nhdr' --json | /usr/bin/python3 -c '
import json, sys
j = json.load(sys.stdin)
assert j[\"format\"] == \"nrrd\" and j[\"dims\"] == [12, 12, 12] and j[\"type\"] == \"float32\"
assert abs(j[\"spacing\"][0] - 2 / 11) < 1e-12 and j[\"origin\"] == [-1, -1, -1]
assert j[\"direction\"] == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
assert j[\"min\"] <= j[\"percentiles\"][\"1\"] <= j[\"percentiles\"][\"50\"] <= j[\"percentiles\"][\"99\"] <= j[\"max\"]
print(\"ok\")'"
fi
check convert 0 "wrote" -- "$exe" convert "$tmp/s.nrrd" "$tmp/c.nhdr" --raw-encoding
check convert-bad-extension 1 "isospline: error: .*c.png: output must be a .nrrd or .nhdr" -- "$exe" convert "$tmp/s.nrrd" "$tmp/c.png"
check info-converted 0 "spacing: +0.25 0.25 0.25" -- "$exe" info "$tmp/c.nhdr"
check info-missing 1 "isospline: error: .*nosuch.nrrd" -- "$exe" info "$tmp/nosuch.nrrd"
check info-bad-raw 1 "isospline: error: --raw" -- "$exe" info "$tmp/s.nrrd" --raw 2,2
check info-type-needs-raw 2 "" -- "$exe" info "$tmp/s.nrrd" --type int16
check generate-unknown-kind 2 "" -- "$exe" generate cube --size 8 -o "$tmp/x.nrrd"
check generate-no-output 2 "" -- "$exe" generate sphere --size 8
check generate-size-1 1 "isospline: error: --size" -- "$exe" generate sphere --size 1 -o "$tmp/x.nrrd"
check generate-bad-extension 1 "isospline: error: .*x.png: output must be a .nrrd or .nhdr" -- "$exe" generate sphere -o "$tmp/x.png"
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\n\nshort' > "$tmp/t.nrrd"
check info-truncated 1 "isospline: error: .*t.nrrd: truncated" -- "$exe" info "$tmp/t.nrrd"
# A raw-encoded float NRRD with a NaN: info reads it slice by slice and refuses it as loadVolume
# does; --allow-nonfinite loads it whole and replaces the NaN.
{ printf 'NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n\n'
  printf '\x00\x00\x80\x3f\x00\x00\xc0\x7f\x00\x00\x00\x40\x00\x00\x40\x40'
  printf '\x00\x00\x80\x40\x00\x00\xa0\x40\x00\x00\xc0\x40\x00\x00\xe0\x40'; } > "$tmp/nan.nrrd"
check info-nan 1 "isospline: error: .*nan.nrrd: 1 samples are NaN or Inf" -- "$exe" info "$tmp/nan.nrrd"
check info-nan-allowed 0 "values: +1 .. 7" -- "$exe" info "$tmp/nan.nrrd" --allow-nonfinite
# mesh on the spline: a raw-encoded NRRD is read slice by slice into the prefilter, a gzip one
# whole; the meshes are the same bytes.
check generate-ml-raw 0 "wrote" -- "$exe" generate marschner-lobb --size 14 --raw-encoding -o "$tmp/mlraw.nrrd"
check convert-ml-gzip 0 "wrote" -- "$exe" convert "$tmp/mlraw.nrrd" "$tmp/mlgz.nrrd"
check mesh-sliced 0 "triangles" -- "$exe" mesh "$tmp/mlraw.nrrd" --iso 0.5 -o "$tmp/raw.ply"
check mesh-whole 0 "triangles" -- "$exe" mesh "$tmp/mlgz.nrrd" --iso 0.5 -o "$tmp/gz.ply"
check mesh-sliced-same 0 "" -- cmp "$tmp/raw.ply" "$tmp/gz.ply"
# render: scene errors exit 1 naming the file (and the JSON pointer), usage errors exit 2.
printf '{"volume": {"generator": "sphere"}, "surfaces": [{"iso": 0}], "colour": 1}' >"$tmp/unknown.json"
# the second comma of line 2 is its byte 37
printf '{\n  "volume": {"generator": "sphere"},,\n}' >"$tmp/syntax.json"
printf '{"volume": {"path": "missing.nrrd"}, "surfaces": [{"iso": 0}]}' >"$tmp/nopath.json"
printf '{"volume": {"generator": "sphere"}, "surfaces": []}' >"$tmp/empty.json"
printf '{"volume": {"generator": "sphere", "size": 0}, "surfaces": [{"iso": 0}]}' >"$tmp/size0.json"
printf '{"volume": {"generator": "sphere"}, "surfaces": [{"iso": 0}], "image": {"samples_per_pixel": -2}}' >"$tmp/spp.json"
check render-no-scene-file 1 "^isospline: error: $tmp/nosuch.json: cannot open" -- "$exe" render "$tmp/nosuch.json"
check render-unknown-key 1 "^isospline: error: $tmp/unknown.json: /colour: unknown key" -- "$exe" render "$tmp/unknown.json"
check render-syntax 1 "^isospline: error: $tmp/syntax.json:2:37: syntax error" -- "$exe" render "$tmp/syntax.json"
check render-bad-path 1 "^isospline: error: $tmp/nopath.json: /volume/path: no such file: $tmp/missing.nrrd" -- "$exe" render "$tmp/nopath.json"
check render-empty-surfaces 1 "^isospline: error: $tmp/empty.json: /surfaces: must list at least one" -- "$exe" render "$tmp/empty.json"
check render-size-0 1 "^isospline: error: $tmp/size0.json: /volume/size: must be an integer >= 2" -- "$exe" render "$tmp/size0.json"
check render-negative-spp 1 "^isospline: error: $tmp/spp.json: /image/samples_per_pixel: must be a positive integer" -- "$exe" render "$tmp/spp.json"
check render-bad-volume-option 1 "^isospline: error: $tmp/none.nrrd: no such file" -- "$exe" render --volume "$tmp/none.nrrd"
check render-negative-spp-option 1 "^isospline: error: --spp: must be a positive integer" -- "$exe" render --spp -1 --print-scene
check render-bad-size 1 "^isospline: error: --size: must be WIDTHxHEIGHT" -- "$exe" render --size 64 --print-scene
check render-bad-sweep 1 "^isospline: error: --iso-sweep: must be FROM:TO:COUNT" -- "$exe" render --iso-sweep 1:2 --print-scene
check render-spp-not-a-number 2 "" -- "$exe" render --spp many
check render-iso-and-sweep 2 "" -- "$exe" render --iso 0.5 --iso-sweep 0:1:3
check render-two-scenes 2 "" -- "$exe" render a.json b.json
check render-unknown-option 2 "" -- "$exe" render --nosuch
# --print-scene prints the effective scene; fed back, it prints the same scene.
check render-print-scene 0 '"generator": "marschner-lobb"' -- "$exe" render --print-scene
"$exe" render --iso 0.3,0.6 --size 80x60 --normals icd --print-scene >"$tmp/printed.json" 2>&1
check render-print-scene-round-trip 0 "" -- cmp <("$exe" render "$tmp/printed.json" --print-scene 2>&1) "$tmp/printed.json"
check render-print-scene-overrides 0 '"normals": "icd"' -- cat "$tmp/printed.json"

check render-raw-on-generator 1 "^isospline: error: --raw: applies to a volume file" -- "$exe" render --raw 4,4,4 --print-scene
# a tiny sweep: numbered outputs, statistics with the documented keys
check render-sweep 0 "" -- "$exe" render --size 16x16 --iso-sweep 0.4:0.6:2 -o "$tmp/sw.png" --stats "$tmp/st.json" -q
check render-sweep-files 0 "" -- test -s "$tmp/sw_000.png" -a -s "$tmp/sw_001.png"
check render-stats-keys 0 "" -- bash -c "for k in rays callbacks roots root_iterations float_rejects float_roots shell_rejects root_isa callback_target rays_per_s load_s prefilter_s bounds_s build_s render_s write_s total_s bounds_macrocells_computed bounds_macrocells_reused active_cells bvh_bytes bvh_quality cell_boxes packet_lanes peak_rss_bytes; do grep -q \"\\\"\$k\\\":\" '$tmp/st.json' || exit 1; done"
if [ -x /usr/bin/python3 ]; then
  # The sweep's second frame reuses the field (no load again) and the macrocells the first computed.
  check render-sweep-reuses 0 "ok" -- /usr/bin/python3 -c "
import json
frames = json.load(open('$tmp/st.json'))['frames']
assert frames[0]['load_s'] > 0 and frames[0]['bounds_macrocells_computed'] > 0, frames[0]
assert frames[1]['load_s'] == 0 and frames[1]['prefilter_s'] == 0, frames[1]
assert frames[1]['bounds_macrocells_reused'] > 0, frames[1]
print('ok')"
fi
# PNG needs no OpenImageIO (render/png_encoder.h); the other formats load the image module on
# first use (render/image_module.h), and a module that cannot load is a clear error that leaves
# no output behind.
check cli-not-linked-to-oiio 0 "" -- bash -c "! readelf -d '$exe' | grep -q OpenImageIO"
check render-png-without-module 0 "" -- env ISOSPLINE_IMAGE_MODULE=/nonexistent/mod.so "$exe" render --size 16x12 -q -o "$tmp/nomod.png"
check render-png-without-module-file 0 "PNG image data, 16 x 12" -- file "$tmp/nomod.png"
check render-exr-without-module 1 "^isospline: error: $tmp/nomod.exr: cannot load the image module isospline_image_oiio.so" -- env ISOSPLINE_IMAGE_MODULE=/nonexistent/mod.so "$exe" render --size 16x12 -q -o "$tmp/nomod.exr"
check render-exr-without-module-tried 1 "^  /nonexistent/mod.so: cannot open shared object file" -- env ISOSPLINE_IMAGE_MODULE=/nonexistent/mod.so "$exe" render --size 16x12 -q -o "$tmp/nomod.exr"
check render-exr-without-module-no-output 0 "" -- bash -c "! ls -a '$tmp' | grep -q 'nomod.*exr'"
for ext in exr jpg tif; do
  check "render-$ext-with-module" 0 "" -- "$exe" render --size 16x12 -q -o "$tmp/mod.$ext"
  check "render-$ext-with-module-file" 0 "" -- test -s "$tmp/mod.$ext"
done
# The AVX2 paths that cpuHasAvx2 chooses (the prefilter's x pass, the macrocell windows, the
# per-cell conversion and quantisation, the root finder's float pass) give the baseline's bits:
# the same EXR, AOVs included, with them turned off (ISOSPLINE_NO_AVX2). 40^3: whole and partial
# groups of rows and macrocells.
check generate-ml40 0 "" -- "$exe" generate marschner-lobb --size 40 -o "$tmp/ml40.nrrd"
isa_render=(render --volume "$tmp/ml40.nrrd" --iso 0.5 --size 96x96 -q)
check render-isa-default 0 "" -- "$exe" "${isa_render[@]}" -o "$tmp/isa_default.exr" --stats "$tmp/isa_default.json"
check render-isa-baseline 0 "" -- env ISOSPLINE_NO_AVX2=1 "$exe" "${isa_render[@]}" -o "$tmp/isa_baseline.exr" --stats "$tmp/isa_baseline.json"
check render-isa-baseline-chosen 0 "" -- bash -c "{ ! grep -qw avx2 /proc/cpuinfo || grep -qE '\"root_isa\": \"avx(2|512)\"' '$tmp/isa_default.json'; } && ! grep -qE '\"root_isa\": \"avx' '$tmp/isa_baseline.json'"
# The cells' callbacks: compiled for AVX-512 where the CPU has it (core/cpu_features.h), for AVX2
# where the root finder is held to AVX2, for the baseline without AVX2; the same image each way.
check render-isa-avx2 0 "" -- env ISOSPLINE_ROOT_ISA=avx2 "$exe" "${isa_render[@]}" -o "$tmp/isa_avx2.exr" --stats "$tmp/isa_avx2.json"
# Each expectation holds where /proc/cpuinfo lists every feature of that compile (x86-64-v3, v4 but
# FMA), LZCNT aside: some VMs hide its flag (abm), and no AVX2 CPU lacks it.
has_flags() { for f in "$@"; do grep -qw "$f" /proc/cpuinfo || return 1; done; }
v3_flags=(avx2 bmi1 bmi2 popcnt f16c movbe)
v4_flags=("${v3_flags[@]}" avx512f avx512dq avx512vl avx512bw avx512cd)
want_default=baseline want_avx2=baseline
has_flags "${v3_flags[@]}" && want_default=avx2 want_avx2=avx2
has_flags "${v4_flags[@]}" && want_default=avx512
check render-callback-target 0 "" -- bash -c "grep -q '\"callback_target\": \"$want_default\"' '$tmp/isa_default.json' && grep -q '\"callback_target\": \"$want_avx2\"' '$tmp/isa_avx2.json' && grep -q '\"callback_target\": \"baseline\"' '$tmp/isa_baseline.json'"
check render-isa-avx2-same-bits 0 "" -- cmp "$tmp/isa_default.exr" "$tmp/isa_avx2.exr"
check render-isa-same-bits 0 "" -- cmp "$tmp/isa_default.exr" "$tmp/isa_baseline.exr"
check render-stdin-scene 0 '"radius": 0.6' -- bash -c "printf '{\"volume\": {\"generator\": \"sphere\"}, \"surfaces\": [{\"iso\": 0}]}' | '$exe' render - --print-scene"
echo "cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
