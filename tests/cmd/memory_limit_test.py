#!/usr/bin/python3
"""Out of memory under a real limit (issues 13 and 17): `isospline render` runs under
`prlimit --as` at address-space limits from far too small to enough, on a volume and on a film
too large for them. Every run must either succeed or exit 1 with an "out of memory" message that
names what was being allocated and for which file or image; never a signal (crash), never a
bare "out of memory", never a partial output.

usage: memory_limit_test.py ISOSPLINE
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

EXE = os.path.abspath(sys.argv[1])
if shutil.which("prlimit") is None:
    print("memory_limit_test: skipped (no prlimit)")
    sys.exit(0)

work = tempfile.mkdtemp(prefix="isospline_oom_")
failures = []
seen = set()


def run_limited(limit_mb, args):
    cmd = ["prlimit", f"--as={limit_mb << 20}", EXE] + args
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def check(label, limit_mb, result, output):
    message = result.stderr.strip().splitlines()[-1] if result.stderr.strip() else ""
    if result.returncode < 0:
        failures.append(f"{label} at {limit_mb} MiB: killed by signal {-result.returncode}: {message}")
    elif result.returncode == 0:
        if not os.path.exists(output):
            failures.append(f"{label} at {limit_mb} MiB: exit 0 without writing {output}")
    else:
        if result.returncode != 1:
            failures.append(f"{label} at {limit_mb} MiB: exit {result.returncode}: {message}")
        if "out of memory" not in message:
            # Below the libraries' own needs the process may fail before main (the loader): that
            # is not ours to word, but it must not be a signal (checked above).
            return False
        # "isospline: error: WHAT: out of memory ..." with a named subject and an object.
        m = re.match(r"isospline: error: (.+?): out of memory (.+)$", message)
        if not m:
            failures.append(f"{label} at {limit_mb} MiB: the message names nothing: {message!r}")
        else:
            seen.add(m.group(2).split()[0])  # the stage's verb: allocating, reading, bounding, building...
        if os.path.exists(output):
            failures.append(f"{label} at {limit_mb} MiB: failed but left {output}")
    return result.returncode == 0


# A 300^3 float volume (103 MiB of samples): reading, prefiltering, macrocells and the BVH each
# need their share, so a sweep of limits fails in each stage in turn.
volume = os.path.join(work, "ml300.nrrd")
subprocess.run([EXE, "generate", "marschner-lobb", "--size", "300", "--raw-encoding", "-o", volume],
               check=True, capture_output=True)
succeeded = False
for limit in range(500, 3001, 60):
    out = os.path.join(work, f"ml_{limit}.png")
    result = run_limited(limit, ["render", "--volume", volume, "--iso", "0.5", "--size", "128x128", "--quiet", "-o", out])
    if check("volume", limit, result, out):
        succeeded = True
        break
if not succeeded:
    failures.append("the 300^3 render never succeeded, even at 3 GiB")

# Films too large for a 4 GiB limit: the film allocation fails, naming the film. An EXR frame
# holds RGBA and AOVs (16384 x 8192: 7 GiB); a PNG frame RGBA only (FrameOptions::aovs), so it
# takes 16384 x 16384 (4 GiB) to fail.
small = os.path.join(work, "sphere.nrrd")
subprocess.run([EXE, "generate", "sphere", "--size", "32", "-o", small], check=True, capture_output=True)
for size, ext, what in (("16384x8192", "exr", "film (RGBA and AOVs)"), ("16384x16384", "png", "film (RGBA)")):
    out = os.path.join(work, "huge." + ext)
    result = run_limited(4096, ["render", "--volume", small, "--size", size, "--quiet", "-o", out])
    check("film", 4096, result, out)
    if result.returncode != 1 or f"{size} {what}" not in result.stderr:
        failures.append(f"film: expected an out-of-memory error naming the {size} {what}, got exit "
                        f"{result.returncode}: {result.stderr.strip()[-300:]}")

shutil.rmtree(work, ignore_errors=True)
print("memory_limit_test: out-of-memory messages seen:", "; ".join(sorted(seen)) or "none")
if len(seen) < 2:
    failures.append(f"expected out-of-memory errors from at least two stages of the volume sweep, saw {sorted(seen)}")
for f in failures:
    print("FAIL", f)
sys.exit(1 if failures else 0)
