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
echo "cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
