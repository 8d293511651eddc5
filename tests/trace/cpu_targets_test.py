#!/usr/bin/python3
"""The program on CPUs it was not built on, through QEMU's user mode (qemu-x86_64 -cpu MODEL).

The cells' callbacks and the root finder exist compiled for the x86-64 baseline, for AVX2 and for
AVX-512 (core/cpu_features.h, KernelTarget), and the float pass picks scalar, SSE2, AVX2 or
AVX-512 kernels at start-up. A build that let AVX-512 code into another path (say, one copy of an
inline function that the linker kept from the AVX-512 file) would still pass every test on an
AVX-512 machine. QEMU's emulated CPUs lack AVX-512 (TCG has none), and Nehalem lacks AVX too, so
there such an instruction stops the program with SIGILL. Each model renders the same scene as the
host and must give:
  - exit 0, no signal;
  - the kernels the model allows (`root_isa`, `callback_target` in the stats);
  - the host's image, bit for bit (every path performs the same operations).
Models: Haswell (x86-64-v3: AVX2 callbacks and kernels) and Nehalem (SSE4.2, no AVX: baseline
callbacks, SSE2 kernels). Plain qemu64 (SSE2 alone) is not
one: a Debian library the program links executes SSE4.1 before main there (also before the
per-target callbacks existed). Exit 77 (skipped) without qemu-x86_64 or off x86-64.

usage: cpu_targets_test.py ISOSPLINE_EXE
"""
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile

SKIP = 77
MODELS = {"Haswell": ("avx2", "avx2"), "Nehalem": ("sse2", "baseline")}


def run(cmd, what):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        sys.exit(f"FAIL {what}: exit {r.returncode}\n{r.stderr[-2000:]}")
    return r


def main():
    exe = sys.argv[1]
    qemu = shutil.which("qemu-x86_64")
    if platform.machine() != "x86_64" or not qemu:
        print("SKIP: needs x86-64 and qemu-x86_64 (Debian package qemu-user)")
        return SKIP
    with tempfile.TemporaryDirectory() as tmp:
        volume = os.path.join(tmp, "ml40.nrrd")
        run([exe, "generate", "marschner-lobb", "--size", "40", "-o", volume], "generate")
        # Medium quality: one cell per primitive, the cells' shells, 16-lane packets where
        # Embree has them (the host) and 8 where not (the models); the EXR holds the AOVs too
        # (depth, normal, position, cell).
        render = ["render", "--volume", volume, "--iso", "0.5", "--size", "64x64", "--bvh-quality", "medium",
                  "--threads", "2", "-q"]

        def image(prefix, name):
            out, stats = os.path.join(tmp, name + ".exr"), os.path.join(tmp, name + ".json")
            run(prefix + [exe] + render + ["-o", out, "--stats", stats], name)
            with open(out, "rb") as f, open(stats) as g:
                return f.read(), json.load(g)

        host, host_stats = image([], "host")
        failures = []
        for model, expected in MODELS.items():
            pixels, stats = image([qemu, "-cpu", model], model)
            got = (stats["root_isa"], stats["callback_target"])
            if got != expected:
                failures.append(f"{model}: root_isa, callback_target {got}, expected {expected}")
            if pixels != host:
                failures.append(f"{model}: the image differs from the host's "
                                f"({host_stats['root_isa']}, {host_stats['callback_target']})")
            print(f"{model}: {got[0]} kernels, {got[1]} callbacks, "
                  f"{'the host image' if pixels == host else 'another image'}")
        if failures:
            sys.exit("FAIL\n" + "\n".join(failures))
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
