#!/usr/bin/python3
"""Hostile-input corpus (issue 17): writes broken NRRD / NIfTI-1/2 / MetaImage / DICOM / raw
files and scenes into a temporary folder, runs `isospline` on each and checks that it exits 1
with a message naming the file (or option), never by a signal, within a time limit, and with a
peak RSS at most 100 MB above that of `isospline --version` (the shared libraries alone, ITK,
OpenImageIO, Embree, CGAL, take about 140 MB of RSS here).

usage: hostile_corpus.py ISOSPLINE [--keep DIR] [--only SUBSTRING]
Run with /usr/bin/python3 (numpy). Each case failed on the code before issue 17 (hang, crash,
exit 0 with wrong data, or gigabytes allocated) unless marked `held`.
"""
import gzip
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zlib

import numpy as np

EXE = os.path.abspath(sys.argv[1])
KEEP = sys.argv[sys.argv.index("--keep") + 1] if "--keep" in sys.argv else None
ONLY = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None
MAX_RSS_MB = 100
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "data")

failures = []
ran = 0
BASE_RSS_MB = 0


def run(name, args, expect_rc=1, names=None, timeout=20, contains=None):
    """Runs isospline ARGS in a child; checks exit code, message, signals, time and memory."""
    global ran
    if ONLY and ONLY not in name and name != "baseline":
        return
    ran += 1
    # os.wait4 gives this child's own peak RSS (RUSAGE_CHILDREN would be the max over all).
    p = subprocess.Popen([EXE] + args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=WORK)
    err_chunks = []
    reader = threading.Thread(target=lambda: err_chunks.append(p.stderr.read()))
    reader.start()
    deadline = time.monotonic() + timeout
    while True:
        pid, status, usage = os.wait4(p.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            p.kill()
            os.wait4(p.pid, 0)
            reader.join()
            failures.append(f"{name}: timed out after {timeout} s (hang)")
            return None
        time.sleep(0.01)
    reader.join()
    p.returncode = os.waitstatus_to_exitcode(status)
    rc = p.returncode if p.returncode >= 0 else 128 - p.returncode
    err = b"".join(err_chunks).decode(errors="replace")
    rss_mb = usage.ru_maxrss / 1024
    problems = []
    if BASE_RSS_MB == 0:
        return rss_mb
    if rc >= 128:
        problems.append(f"killed by signal {rc - 128}")
    elif rc != expect_rc:
        problems.append(f"exit {rc}, expected {expect_rc}")
    if expect_rc == 1:
        for n in names or []:
            if n not in err:
                problems.append(f"message does not name {n!r}")
        if "isospline: error:" not in err:
            problems.append("no 'isospline: error:' message")
    if contains and contains not in err:
        problems.append(f"message lacks {contains!r}")
    if rss_mb > BASE_RSS_MB + MAX_RSS_MB:
        problems.append(f"peak RSS {rss_mb:.0f} MB, more than {MAX_RSS_MB} MB above the {BASE_RSS_MB:.0f} MB of --version")
    if problems:
        failures.append(f"{name}: {'; '.join(problems)}\n    stderr: {err.strip()[-400:]}")


def write(name, data):
    path = os.path.join(WORK, name)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)
    return path


def fifo(name):
    path = os.path.join(WORK, name)
    os.mkfifo(path)
    return path


# ---------------------------------------------------------------- NRRD
def nrrd_header(sizes, type_="short", encoding="raw", extra="", space="spacings: 1 1 1"):
    return (f"NRRD0004\ntype: {type_}\ndimension: 3\nsizes: {' '.join(map(str, sizes))}\n"
            f"{space}\nendian: little\nencoding: {encoding}\n{extra}").encode()


def nrrd_cases():
    small = np.arange(4 * 4 * 4, dtype="<i2").tobytes()
    ok = write("nrrd/ok.nrrd", nrrd_header((4, 4, 4)) + b"\n" + small)
    run("nrrd/ok (control)", ["info", ok], expect_rc=0)
    # A FIFO as the volume and as an NHDR data file (hung forever).
    run("nrrd/fifo volume", ["info", fifo("nrrd/fifo.nrrd")], names=["fifo.nrrd", "FIFO"], timeout=10)
    fifo("nrrd/data.fifo")
    run("nrrd/nhdr data file fifo", ["info", write("nrrd/fifo.nhdr", nrrd_header((4, 4, 4), extra="data file: data.fifo\n"))],
        names=["data.fifo", "FIFO"], timeout=10)
    os.makedirs(os.path.join(WORK, "nrrd/adir"), exist_ok=True)
    run("nrrd/nhdr data file dir", ["info", write("nrrd/dir.nhdr", nrrd_header((4, 4, 4), extra="data file: adir\n"))],
        names=["adir", "directory"])
    run("nrrd/nhdr data file /dev/zero", ["info", write("nrrd/zero.nhdr", nrrd_header((4, 4, 4), extra="data file: /dev/zero\n"))],
        names=["/dev/zero", "device"])
    # Sizes that lie: a 1 KB file claiming 800^3 int16 (took 3.1 GB and 17 s).
    run("nrrd/raw claims 800^3", ["info", write("nrrd/huge.nrrd", nrrd_header((800, 800, 800)) + b"\n" + b"\0" * 1000)],
        names=["huge.nrrd", "truncated"], timeout=10)
    gz = gzip.compress(b"\0" * 100000)
    run("nrrd/gzip claims 800^3", ["info", write("nrrd/hugegz.nrrd", nrrd_header((800, 800, 800), encoding="gzip") + b"\n" + gz)],
        names=["hugegz.nrrd", "truncated"], timeout=10)
    run("nrrd/ascii claims 800^3", ["info", write("nrrd/hugeascii.nrrd", nrrd_header((800, 800, 800), encoding="ascii") + b"\n" + b"1 " * 500)],
        names=["hugeascii.nrrd", "truncated"], timeout=10)
    # Compression cut and corrupted.
    data = np.arange(16 * 16 * 16, dtype="<i2").tobytes()
    gz = gzip.compress(data)
    hdr = nrrd_header((16, 16, 16), encoding="gzip") + b"\n"
    for cut in (len(gz) // 2, len(gz) - 4, len(gz) - 8):  # mid-stream, in the CRC/size trailer
        run(f"nrrd/gzip cut at {cut}", ["info", write(f"nrrd/cut{cut}.nrrd", hdr + gz[:cut])], names=[f"cut{cut}.nrrd"])
    bad_crc = bytearray(gz)
    bad_crc[-8] ^= 0xFF  # CRC32 of the trailer
    run("nrrd/gzip bad crc", ["info", write("nrrd/badcrc.nrrd", hdr + bytes(bad_crc))], names=["badcrc.nrrd", "corrupt"])
    # ASCII out of the type's range.
    run("nrrd/ascii short overflow", ["info", write("nrrd/ascii.nrrd", nrrd_header((2, 1, 1), encoding="ascii") + b"\n1 99999999999999999999\n")],
        names=["ascii.nrrd", "range"])
    run("nrrd/ascii uchar 256", ["info", write("nrrd/ascii8.nrrd", nrrd_header((2, 1, 1), type_="uchar", encoding="ascii") + b"\n1 256\n")],
        names=["ascii8.nrrd", "range"])
    # Geometry extremes: one rule for every format.
    for label, spacing in (("1e-20", "1e-20"), ("1e15", "1e15")):
        p = write(f"nrrd/spacing{label}.nrrd", nrrd_header((4, 4, 4), space=f"spacings: {spacing} {spacing} {spacing}") + b"\n" + small)
        run(f"nrrd/spacing {label} render", ["render", "--volume", p, "--iso", "30", "--size", "16x16", "-o", os.path.join(WORK, "s.png")],
            names=[f"spacing{label}.nrrd", "geometry"])
    p = write("nrrd/origin1e300.nrrd", nrrd_header((4, 4, 4), space="space: left-posterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (1e300,0,0)") + b"\n" + small)
    run("nrrd/origin 1e300", ["render", "--volume", p, "--iso", "30", "--size", "16x16", "-o", os.path.join(WORK, "s.png")],
        names=["origin1e300.nrrd", "geometry"])
    # The slab: a dimension of 1 (blank image and a false warning).
    slab = write("nrrd/slab.nrrd", nrrd_header((1, 100, 100), type_="float") + b"\n" + np.random.default_rng(1).random(10000, dtype=np.float32).tobytes())
    run("nrrd/slab 1x100x100 render", ["render", "--volume", slab, "--iso", "0.5", "--size", "16x16", "-o", os.path.join(WORK, "slab.png")],
        names=["slab.nrrd", "at least 2 samples"])
    # `mesh` on the slab wrote an empty mesh with "isovalue is not crossed" and exit 0.
    run("nrrd/slab 1x100x100 mesh", ["mesh", slab, "--iso", "0.5", "-o", os.path.join(WORK, "slab.ply")],
        names=["slab.nrrd", "at least 2 samples"])
    run("nrrd/slab 1x100x100 mesh --samples", ["mesh", slab, "--iso", "0.5", "--samples", "-o", os.path.join(WORK, "slab2.ply")],
        names=["slab.nrrd", "at least 2 samples"])
    # held: NaN samples were refused by the NRRD reader already.
    nan = np.zeros(64, dtype="<f4")
    nan[5] = np.nan
    run("nrrd/nan (held)", ["info", write("nrrd/nan.nrrd", nrrd_header((4, 4, 4), type_="float") + b"\n" + nan.tobytes())],
        names=["nan.nrrd", "NaN"])


# ---------------------------------------------------------------- NIfTI
def nifti1(dims=(4, 4, 4), datatype=4, bitpix=16, pixdim=(1, 1, 1, 1), vox_offset=352.0, sform=None,
           qform_code=0, quatern=(0, 0, 0), magic=b"n+1\0", data=None, slope=0.0, inter=0.0):
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    dim = [3, dims[0], dims[1], dims[2], 1, 1, 1, 1]
    struct.pack_into("<8h", h, 40, *dim)
    struct.pack_into("<hh", h, 70, datatype, bitpix)
    struct.pack_into("<8f", h, 76, pixdim[0], pixdim[1], pixdim[2], pixdim[3], 0, 0, 0, 0)
    struct.pack_into("<fff", h, 108, vox_offset, slope, inter)
    struct.pack_into("<hh", h, 252, qform_code, 1 if sform is not None else 0)
    struct.pack_into("<6f", h, 256, *quatern, 0, 0, 0)
    rows = sform if sform is not None else [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]
    for r in range(3):
        struct.pack_into("<4f", h, 280 + 16 * r, *rows[r])
    h[344:348] = magic
    if data is None:
        n = dims[0] * dims[1] * dims[2]
        data = np.arange(n, dtype="<i2").tobytes() if datatype == 4 else np.arange(n, dtype="<f4").tobytes()
    return bytes(h) + b"\0" * 4 + data


def nifti2(dims=(4, 4, 4), data=None):
    h = bytearray(540)
    struct.pack_into("<i", h, 0, 540)
    h[4:12] = b"n+2\0\r\n\x1a\n"
    struct.pack_into("<hh", h, 12, 4, 16)
    struct.pack_into("<8q", h, 16, 3, dims[0], dims[1], dims[2], 1, 1, 1, 1)
    struct.pack_into("<8d", h, 104, 1, 1, 1, 1, 0, 0, 0, 0)
    struct.pack_into("<q", h, 168, 544)
    struct.pack_into("<ii", h, 344, 0, 1)
    for r in range(3):
        row = [0.0] * 4
        row[r] = 1.0
        struct.pack_into("<4d", h, 400 + 32 * r, *row)
    if data is None:
        data = np.arange(dims[0] * dims[1] * dims[2], dtype="<i2").tobytes()
    return bytes(h) + b"\0" * 4 + data


def nifti_cases():
    ok = write("nii/ok.nii", nifti1())
    run("nii/ok (control)", ["info", ok], expect_rc=0)
    nan = float("nan")
    # A NaN sform aborted inside ITK/VNL.
    run("nii/nan sform", ["info", write("nii/nansform.nii", nifti1(sform=[[nan, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]))],
        names=["nansform.nii", "sform"])
    run("nii/singular sform", ["info", write("nii/singular.nii", nifti1(sform=[[1, 0, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0]]))],
        names=["singular.nii", "singular"])
    run("nii/pixdim 0 (was 1)", ["info", write("nii/pixdim0.nii", nifti1(pixdim=(1, 0, 1, 1), qform_code=1))],
        names=["pixdim0.nii", "pixdim"])
    run("nii/pixdim nan", ["info", write("nii/pixdimnan.nii", nifti1(pixdim=(1, nan, 1, 1), qform_code=1))],
        names=["pixdimnan.nii", "pixdim"])
    run("nii/scl_slope inf", ["info", write("nii/slope.nii", nifti1(slope=float("inf")))], names=["slope.nii", "scl_slope"])
    # Analyze: refused explicitly.
    run("nii/bad magic (Analyze)", ["info", write("nii/analyze.nii", nifti1(magic=b"xxxx"))], names=["analyze.nii", "Analyze"])
    # NaN voxels in a float NIfTI (accepted without a word).
    vox = np.zeros(64, dtype="<f4")
    vox[3] = np.nan
    run("nii/nan voxels", ["info", write("nii/nanvox.nii", nifti1(datatype=16, bitpix=32, data=vox.tobytes()))],
        names=["nanvox.nii", "NaN"])
    # Truncated .nii (missing voxels read as 0) and at every header boundary.
    full = nifti1(dims=(16, 16, 16))
    run("nii/truncated data", ["info", write("nii/trunc.nii", full[:352 + 1000])], names=["trunc.nii", "truncated"])
    for cut in (0, 3, 4, 39, 40, 56, 70, 76, 108, 252, 280, 344, 347, 348, 351):
        run(f"nii/cut at {cut}", ["info", write(f"nii/cut{cut}.nii", full[:cut])], names=[f"cut{cut}.nii"])
    gz = gzip.compress(full)
    run("nii.gz/truncated", ["info", write("nii/trunc.nii.gz", gz[:len(gz) // 2])], names=["trunc.nii.gz"])
    run("nii.gz/trailer cut", ["info", write("nii/trailer.nii.gz", gz[:-6])], names=["trailer.nii.gz"])
    bad = bytearray(gz)
    bad[-8] ^= 0xFF
    run("nii.gz/bad crc", ["info", write("nii/badcrc.nii.gz", bytes(bad))], names=["badcrc.nii.gz", "corrupt"])
    # Sizes that lie: NIfTI-1 and NIfTI-2 claiming 1200^3 (NIfTI-2: 6.9 GB).
    run("nii/claims 1200^3", ["info", write("nii/huge.nii", nifti1(dims=(1200, 1200, 1200), data=b"\0" * 1000))],
        names=["huge.nii", "truncated"], timeout=10)
    run("nii2/claims 1200^3", ["info", write("nii/huge2.nii", nifti2(dims=(1200, 1200, 1200), data=b"\0" * 1000))],
        names=["huge2.nii", "truncated"], timeout=10)
    run("nii2.gz/claims 1200^3", ["info", write("nii/huge2.nii.gz", gzip.compress(nifti2(dims=(1200, 1200, 1200), data=b"\0" * 1000)))],
        names=["huge2.nii.gz", "truncated"], timeout=10)
    run("nii/fifo", ["info", fifo("nii/fifo.nii")], names=["fifo.nii", "FIFO"], timeout=10)


# ---------------------------------------------------------------- MetaImage
def mhd(dims=(4, 4, 4), data_file="LOCAL", compressed=False, spacing="1 1 1", extra=""):
    c = "True" if compressed else "False"
    return (f"ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
            f"CompressedData = {c}\n{extra}ElementSpacing = {spacing}\nDimSize = {' '.join(map(str, dims))}\n"
            f"ElementType = MET_SHORT\nElementDataFile = {data_file}\n").encode()


def metaimage_cases():
    data = np.arange(16 * 16 * 16, dtype="<i2").tobytes()
    run("mha/ok (control)", ["info", write("mha/ok.mha", mhd((16, 16, 16)) + data)], expect_rc=0)
    z = zlib.compress(data)
    run("mha/compressed ok (control)", ["info", write("mha/zok.mha", mhd((16, 16, 16), compressed=True) + z)], expect_rc=0)
    run("mha/compressed truncated", ["info", write("mha/ztrunc.mha", mhd((16, 16, 16), compressed=True) + z[:len(z) // 2])],
        names=["ztrunc.mha"])
    bad = bytearray(z)
    for i in range(10, len(bad) - 10, 7):
        bad[i] ^= 0x5A
    run("mha/compressed corrupt", ["info", write("mha/zbad.mha", mhd((16, 16, 16), compressed=True) + bytes(bad))],
        names=["zbad.mha"])
    badsum = bytearray(z)
    badsum[-1] ^= 0xFF  # the Adler-32 checksum
    run("mha/compressed bad checksum", ["info", write("mha/zsum.mha", mhd((16, 16, 16), compressed=True) + bytes(badsum))],
        names=["zsum.mha"])
    # A compressed MHA claiming 800^3 (4.1 GB, exit 0 with zeros).
    run("mha/compressed claims 800^3", ["info", write("mha/zhuge.mha", mhd((800, 800, 800), compressed=True) + zlib.compress(b"\0" * 100000))],
        names=["zhuge.mha"], timeout=10)
    os.makedirs(os.path.join(WORK, "mha/adir"), exist_ok=True)
    run("mhd/data file is a directory", ["info", write("mha/dir.mhd", mhd(data_file="adir"))], names=["adir", "directory"])
    fifo("mha/data.fifo")
    run("mhd/data file is a fifo", ["info", write("mha/fifo.mhd", mhd(data_file="data.fifo"))], names=["data.fifo", "FIFO"], timeout=10)
    run("mhd/data file /dev/zero", ["info", write("mha/zero.mhd", mhd(data_file="/dev/zero"))], names=["/dev/zero", "device"])
    run("mhd/missing pattern files", ["info", write("mha/pattern.mhd", mhd(data_file="slice%03d.raw 1 4 1 2"))],
        names=["slice001.raw"])
    run("mha/spacing 0", ["info", write("mha/sp0.mha", mhd(spacing="1 0 1") + data[:128])], names=["sp0.mha", "spacing"])
    run("mha/spacing nan", ["info", write("mha/spnan.mha", mhd(spacing="1 nan 1") + data[:128])], names=["spnan.mha"])
    run("mha/transform singular", ["info", write("mha/rot.mha", mhd(extra="TransformMatrix = 1 0 0 1 0 0 0 0 1\n") + data[:128])],
        names=["rot.mha", "singular"])
    run("mha/fifo", ["info", fifo("mha/fifo.mha")], names=["fifo.mha", "FIFO"], timeout=10)


# ---------------------------------------------------------------- DICOM (from the shared data)
def dicom_cases():
    src = os.path.join(DATA, "itkelastix-ct-dicom")
    if not os.path.isdir(src):
        print("hostile_corpus: skipping DICOM cases (no ../shared/data/itkelastix-ct-dicom)")
        return
    series = os.path.join(WORK, "dicom/series")
    os.makedirs(series)
    files = sorted(f for f in os.listdir(src) if f.endswith(".dcm"))[:6]
    for f in files:
        shutil.copy(os.path.join(src, f), series)
    run("dicom/ok (control)", ["info", series], expect_rc=0)
    victim = os.path.join(series, files[3])
    size = os.path.getsize(victim)
    with open(victim, "r+b") as f:
        f.truncate(size - 5000)
    run("dicom/slice cut short", ["info", series], names=[files[3], "truncated"])

    # One byte changed in a real slice. Debian's GDCM is built with assertions: the first two
    # aborted inside GDCM (SIGABRT), the third overread its buffer (SIGSEGV); the fourth read
    # with a warning on stderr that GDCM then ignored (exit 0). Each must be an error naming the
    # file, both read alone and as part of a series (GDCM's series scan parsed every file first).
    original = open(os.path.join(src, files[0]), "rb").read()

    def mutated(name, find, offset, value):
        at = original.index(find) + offset
        data = bytearray(original)
        data[at] = value
        return name, bytes(data)

    cases = [
        # (0002,0003) Media Storage SOP Instance UID with VR "Uy": GDCM asserts in the meta group.
        (mutated("metavr.dcm", b"\x02\x00\x03\x00UI", 5, ord("y")), ["metavr.dcm", "unknown VR"]),
        # An item delimiter (FFFE,E00D) whose group no longer reads FFFE: GDCM asserts.
        (mutated("itemdelim.dcm", b"\xfe\xff\x0d\xe0\x00\x00\x00\x00", 1, 0xD5), ["itemdelim.dcm"]),
        # Columns (0028,0011) 512 -> 22528: GDCM copies 22528 x 512 pixels out of a 512 x 512 element.
        (mutated("columns.dcm", b"\x28\x00\x11\x00\x02\x00\x00\x00", 9, 0x58), ["columns.dcm", "Pixel Data"]),
        # (0008,0008) Image Type renumbered (0008,0070), the Manufacturer's tag: GDCM warned and
    # kept one of the two.
        (mutated("duplicate.dcm", b"\x08\x00\x08\x00\x1c\x00\x00\x00ORIG", 2, 0x70), ["duplicate.dcm", "GDCM"]),
    ]
    for (name, data), names in cases:
        run(f"dicom/{name} alone", ["info", write(f"dicom/alone/{name}", data)], names=names)
        folder = os.path.join(WORK, f"dicom/series-{name}")
        shutil.copytree(series, folder)
        shutil.copy(os.path.join(src, files[3]), folder)  # whole again (cut short above)
        with open(os.path.join(folder, files[0]), "wb") as f:
            f.write(data)
        run(f"dicom/{name} in a series", ["info", folder], names=[files[0]] + names[1:])
    # A README beside the slices is not DICOM: skipped, as GDCM's scanner did.
    readme = os.path.join(WORK, "dicom/series-readme")
    shutil.copytree(series, readme)
    shutil.copy(os.path.join(src, files[3]), readme)
    with open(os.path.join(readme, "README.txt"), "w") as f:
        f.write("scanner notes\n")
    run("dicom/README beside the slices (control)", ["info", readme], expect_rc=0)
    # A missing slice: ITK warned "Non uniform sampling" and we read the series at the mean
    # spacing, stretching the anatomy around the gap.
    gap = os.path.join(WORK, "dicom/series-gap")
    shutil.copytree(readme, gap)
    os.remove(os.path.join(gap, files[3]))
    run("dicom/a missing slice", ["info", gap], names=["series-gap", files[4], "missing slice"])


# ---------------------------------------------------------------- generators, scenes, options
def other_cases():
    out = os.path.join(WORK, "noise.nrrd")
    run("generate/noise 1e308", ["generate", "sphere", "--size", "8", "--noise", "1e308", "-o", out], names=["--noise"])
    if os.path.exists(out):
        failures.append("generate/noise 1e308: wrote the output anyway")
    scene = ('{"volume": {"generator": "sphere", "size": 16}, "surfaces": [{"iso": 0}],'
             ' "camera": {"type": "perspective", "eye": [1e20, 0, 0], "look_at": [0, 0, 0]}}')
    run("scene/camera eye 1e20", ["render", write("scenes/eye.json", scene.encode()), "--size", "16x16", "-o", os.path.join(WORK, "eye.png")],
        names=["camera.eye"])
    # A light direction of [1e200]*3 left the surface unlit: it must render as [1, 1, 1] does.
    images = []
    for label, d in (("unit", "[1, 1, 1]"), ("huge", "[1e200, 1e200, 1e200]")):
        s = ('{"volume": {"generator": "sphere", "size": 16}, "surfaces": [{"iso": 0}],'
             f' "lights": [{{"type": "directional", "direction": {d}}}]}}')
        img = os.path.join(WORK, f"light_{label}.png")
        run(f"scene/light {label}", ["render", write(f"scenes/light_{label}.json", s.encode()), "--size", "24x24", "-o", img], expect_rc=0)
        images.append(img)
    if (not ONLY or "light" in ONLY) and all(os.path.exists(i) for i in images):
        if open(images[0], "rb").read() != open(images[1], "rb").read():
            failures.append("scene/light 1e200: the image differs from the one lit along [1, 1, 1]")
    # -o into a folder that cannot be created: the message names the option and the folder.
    write("notadir", b"x")
    run("render/-o folder", ["render", "--size", "8x8", "-o", os.path.join(WORK, "notadir/sub/x.png")], names=["-o", "notadir"])
    run("raw/dev zero", ["info", "/dev/zero", "--raw", "4,4,4", "--type", "int16"], names=["/dev/zero", "device"])


if __name__ == "__main__":
    WORK = KEEP or tempfile.mkdtemp(prefix="isospline_hostile_")
    os.makedirs(WORK, exist_ok=True)
    BASE_RSS_MB = run("baseline", ["--version"], expect_rc=0)
    ran = 0
    try:
        for group in (nrrd_cases, nifti_cases, metaimage_cases, dicom_cases, other_cases):
            group()
    finally:
        if not KEEP:
            shutil.rmtree(WORK, ignore_errors=True)
    for f in failures:
        print("FAIL", f)
    print(f"hostile_corpus: {ran - len(failures)} of {ran} cases passed")
    sys.exit(1 if failures else 0)
