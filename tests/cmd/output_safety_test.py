#!/usr/bin/python3
"""Atomic outputs (issue 17): full disks and signals never leave a partial file.

usage: output_safety_test.py ISOSPLINE
1. Full disk: for each output kind (PNG, EXR, PLY, OBJ, STL, OFF, NRRD, NHDR, stats JSON) the
   command writes into a nearly full small tmpfs over an existing target: exit 1, a message
   naming the target, the old target intact, no temporary left. Needs root (mount); exits 77
   (ctest: skipped) without it.
2. Signals: SIGINT and SIGTERM at random moments of a render that writes a large EXR over an
   old one: afterwards the target is the old file or byte-identical to a complete render (the
   EXR output is deterministic), and no temporary file is left.
"""
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

EXE = os.path.abspath(sys.argv[1])
failures = []


def listing(folder):
    return sorted(os.listdir(folder))


def full_disk(work):
    mnt = os.path.join(work, "tiny")
    os.makedirs(mnt)
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", mnt],
                                           capture_output=True).returncode != 0:
        print("output_safety: skipping the full-disk cases (needs root and tmpfs)")
        return False
    try:
        scene = os.path.join(work, "sphere.json")
        with open(scene, "w") as f:
            f.write('{"volume": {"generator": "sphere", "size": 24}, "surfaces": [{"iso": 0}]}')
        cases = [
            ("png", ["render", "--size", "400x400", "-o", "{t}"], "old.png"),
            ("exr", ["render", "--size", "200x200", "-o", "{t}"], "old.exr"),
            ("ply", ["mesh", scene, "--refine", "4", "-o", "{t}"], "old.ply"),
            ("obj", ["mesh", scene, "--refine", "4", "-o", "{t}"], "old.obj"),
            ("stl", ["mesh", scene, "--refine", "4", "-o", "{t}"], "old.stl"),
            ("off", ["mesh", scene, "--refine", "4", "-o", "{t}"], "old.off"),
            ("nrrd", ["generate", "sphere", "--size", "64", "--raw-encoding", "-o", "{t}"], "old.nrrd"),
            ("nhdr", ["generate", "sphere", "--size", "64", "--raw-encoding", "-o", "{t}"], "old.nhdr"),
            ("stats", ["render", "--size", "8x8", "-o", os.path.join(work, "s.png"), "--stats", "{t}"], "old.json"),
        ]
        for kind, args, name in cases:
            for f in listing(mnt):
                os.remove(os.path.join(mnt, f))
            target = os.path.join(mnt, name)
            with open(target, "wb") as f:
                f.write(b"old contents\n")
            # Fill the disk up to a few KB: room for the old file, none for a new one.
            filler = os.path.join(mnt, "filler")
            room = 4096 if kind != "stats" else 0
            st = os.statvfs(mnt)
            with open(filler, "wb") as f:
                f.write(b"\0" * max(0, st.f_bavail * st.f_frsize - room))
            p = subprocess.run([EXE] + [a.format(t=target) for a in args], capture_output=True, text=True)
            problems = []
            if p.returncode != 1:
                problems.append(f"exit {p.returncode}, expected 1")
            if target not in p.stderr and os.path.splitext(target)[0] not in p.stderr:
                problems.append("message does not name the target")
            if open(target, "rb").read() != b"old contents\n":
                problems.append("the old target was changed")
            left = [f for f in listing(mnt) if f not in (name, "filler")]
            if left:
                problems.append(f"files left behind: {left}")
            if problems:
                failures.append(f"full disk {kind}: {'; '.join(problems)}\n    stderr: {p.stderr.strip()[-300:]}")
    finally:
        subprocess.run(["umount", mnt])
    return True


def signals(work):
    folder = os.path.join(work, "sig")
    os.makedirs(folder)
    target = os.path.join(folder, "big.exr")
    args = [EXE, "render", "--size", "900x900", "-o", target]
    start = time.monotonic()
    subprocess.run(args, capture_output=True, check=True)
    duration = time.monotonic() - start
    reference = open(target, "rb").read()
    old = b"old contents\n"
    rng = random.Random(17)
    outcomes = {"old": 0, "new": 0}
    for n in range(12):
        with open(target, "wb") as f:
            f.write(old)
        sig = signal.SIGINT if n % 2 == 0 else signal.SIGTERM
        p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # Spread over the second half of the run, where the image is encoded and written.
        time.sleep(duration * rng.uniform(0.5, 1.15))
        p.send_signal(sig)
        p.wait()
        data = open(target, "rb").read()
        if data == old:
            outcomes["old"] += 1
        elif data == reference:
            outcomes["new"] += 1
        else:
            failures.append(f"signal {sig.name} run {n}: the target is neither the old file nor the complete image "
                            f"({len(data)} bytes)")
        left = [f for f in listing(folder) if f != "big.exr"]
        if left:
            failures.append(f"signal {sig.name} run {n}: temporary files left: {left}")
            for f in left:
                os.remove(os.path.join(folder, f))
    print(f"output_safety: signals: target old {outcomes['old']} times, complete new {outcomes['new']} times "
          f"(render {duration:.2f} s)")


if __name__ == "__main__":
    work = tempfile.mkdtemp(prefix="isospline_outputs_")
    try:
        ran_disk = full_disk(work)
        signals(work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for f in failures:
        print("FAIL", f)
    if failures:
        sys.exit(1)
    print("output_safety: all cases passed" + ("" if ran_disk else " (full-disk cases skipped)"))
