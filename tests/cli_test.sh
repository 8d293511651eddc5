#!/usr/bin/env bash
# Command-line contract (design.md): help, version, usage errors exit 2, errors exit 1 with
# `isospline: error:`. Usage: cli_test.sh PATH/TO/isospline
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
# Volume commands (issue 3): generate -> info -> convert, and their errors.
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
check info-converted 0 "spacing: +0.25 0.25 0.25" -- "$exe" info "$tmp/c.nhdr"
check info-missing 1 "isospline: error: .*nosuch.nrrd" -- "$exe" info "$tmp/nosuch.nrrd"
check info-bad-raw 1 "isospline: error: --raw" -- "$exe" info "$tmp/s.nrrd" --raw 2,2
check info-type-needs-raw 2 "" -- "$exe" info "$tmp/s.nrrd" --type int16
check generate-unknown-kind 2 "" -- "$exe" generate cube --size 8 -o "$tmp/x.nrrd"
check generate-no-output 2 "" -- "$exe" generate sphere --size 8
check generate-size-1 1 "isospline: error: --size" -- "$exe" generate sphere --size 1 -o "$tmp/x.nrrd"
check generate-bad-extension 1 "isospline: error: .*x.png" -- "$exe" generate sphere -o "$tmp/x.png"
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\n\nshort' > "$tmp/t.nrrd"
check info-truncated 1 "isospline: error: .*t.nrrd: truncated" -- "$exe" info "$tmp/t.nrrd"
echo "cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
