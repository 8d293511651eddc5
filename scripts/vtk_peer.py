#!/usr/bin/python3
"""The VTK peer of the benchmarks (issues 13 and 14), timed inside scripts/bench.py's run: the path a
ParaView user takes to a first image of an isosurface, and Flying Edges alone.

  vtk_peer.py first-image VOLUME --iso X [--size 1024] [--threads 2] [--runs 3] [--png OUT.png]
      Reads VOLUME (vtkNrrdReader / vtkNIFTIImageReader, or numpy -> vtkImageData for NRRD forms
      vtkNrrdReader cannot read), vtkFlyingEdges3D at X, then a vtkRenderWindow of SIZE x SIZE on an
      Xvfb display this script starts, rendered by Mesa llvmpipe (LIBGL_ALWAYS_SOFTWARE=1,
      GALLIUM_DRIVER=llvmpipe, LP_NUM_THREADS=THREADS), the first frame read back
      (vtkWindowToImageFilter) and written (vtkPNGWriter). Each run is a fresh process sharing the
      one display; "first_image_s" runs from the reader's start to the PNG written (the Python and
      VTK imports, "import_s", are left out: they favour VTK).
  vtk_peer.py fe VOLUME --iso X [--threads 2] [--runs 3]
      vtkFlyingEdges3D alone (the read not timed), a new filter per run.

Both print one JSON object on the last line of standard output: per-run figures, their medians, the
triangle count, the SMP backend and thread count, and (first-image) the OpenGL renderer string, so
a reader can check that the image came from llvmpipe. Use /usr/bin/python3 (Debian's python3-vtk9).
"""
import argparse
import gzip
import json
import os
import re
import statistics
import subprocess
import sys
import time

T_START = time.perf_counter()

# Only the modules used: `import vtk` would also load vtkIOMPIImage, whose object-factory override
# of vtkNrrdReader (vtkPNrrdReader) fails without an MPI controller.
from vtkmodules.vtkCommonCore import vtkSMPTools, vtkVersion  # noqa: E402
from vtkmodules.vtkCommonDataModel import vtkImageData  # noqa: E402
from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D  # noqa: E402
from vtkmodules.vtkIOImage import vtkNIFTIImageReader, vtkNrrdReader, vtkPNGWriter  # noqa: E402

IMPORT_S = time.perf_counter() - T_START

NRRD_TYPES = {"short": "i2", "int16": "i2", "signed short": "i2", "ushort": "u2", "unsigned short": "u2",
              "uint16": "u2", "uchar": "u1", "unsigned char": "u1", "uint8": "u1", "char": "i1",
              "signed char": "i1", "int8": "i1", "int": "i4", "int32": "i4", "signed int": "i4",
              "uint": "u4", "unsigned int": "u4", "uint32": "u4", "float": "f4", "double": "f8"}


def nrrd_header(path):
    with open(path, "rb") as f:
        head = f.read(65536)
    end = head.find(b"\n\n")
    text = head[: end if end >= 0 else len(head)].decode("latin-1")
    fields = {}
    for line in text.splitlines()[1:]:
        if line.startswith("#") or ":" not in line:
            continue
        key, value = line.split(":", 1)
        fields[key.strip().lower()] = value.strip().lstrip("=").strip()
    return fields, (end + 2 if end >= 0 else None)


def vtk_nrrd_can_read(fields):
    """vtkNrrdReader (9.1) reads raw (and ascii) encodings from one data file."""
    data_file = fields.get("data file", fields.get("datafile", ""))
    return fields.get("encoding", "raw") == "raw" and not ("%" in data_file or data_file.upper().startswith("LIST"))


def read_nrrd_numpy(path, fields, offset):
    """NRRD into numpy: raw or gzip, attached or detached, a single data file or a %d pattern."""
    import numpy as np
    sizes = [int(s) for s in fields["sizes"].split()]
    dtype = np.dtype(NRRD_TYPES[fields["type"].lower()])
    if dtype.itemsize > 1:
        dtype = dtype.newbyteorder(">" if fields.get("endian", "little") == "big" else "<")
    data_file = fields.get("data file", fields.get("datafile"))
    folder = os.path.dirname(path)
    if data_file is None:
        files, skip = [path], offset
    elif "%" in data_file:
        pattern, first, last, step = data_file.split()[:4]
        files = [os.path.join(folder, pattern % i) for i in range(int(first), int(last) + 1, int(step))]
        skip = 0
    else:
        files, skip = [os.path.join(folder, data_file)], 0
    chunks = []
    for name in files:
        with open(name, "rb") as f:
            f.seek(skip)
            raw = f.read()
        if fields.get("encoding", "raw") in ("gzip", "gz"):
            raw = gzip.decompress(raw)
        count = len(raw) // dtype.itemsize
        chunks.append(np.frombuffer(raw, dtype=dtype, count=count))
    flat = np.concatenate(chunks) if len(chunks) > 1 else chunks[0]
    n = sizes[0] * sizes[1] * sizes[2]
    flat = flat[-n:] if fields.get("byte skip") == "-1" else flat[:n]
    spacing = [1.0, 1.0, 1.0]
    if "spacings" in fields:
        spacing = [float(s) for s in fields["spacings"].split()]
    elif "space directions" in fields:
        vectors = re.findall(r"\(([^)]*)\)", fields["space directions"])
        spacing = [sum(float(c) ** 2 for c in v.split(",")) ** 0.5 for v in vectors]
    return numpy_image(flat.astype(flat.dtype.newbyteorder("=")), sizes, spacing)


def numpy_image(flat, sizes, spacing):
    from vtkmodules.util import numpy_support
    image = vtkImageData()
    image.SetDimensions(*sizes)
    image.SetSpacing(*spacing)
    array = numpy_support.numpy_to_vtk(flat, deep=False)
    array.SetName("scalars")
    image.GetPointData().SetScalars(array)
    image._keep = flat  # numpy_to_vtk(deep=False) needs the buffer alive
    return image


def read_volume(path):
    """(vtkImageData, reader name). The reader runs inside the caller's timing."""
    lower = path.lower()
    if lower.endswith((".nii", ".nii.gz")):
        reader = vtkNIFTIImageReader()
        reader.SetFileName(path)
        reader.Update()
        return reader.GetOutput(), "vtkNIFTIImageReader"
    if lower.endswith((".nrrd", ".nhdr")):
        fields, offset = nrrd_header(path)
        if vtk_nrrd_can_read(fields):
            reader = vtkNrrdReader()
            reader.SetFileName(path)
            reader.Update()
            return reader.GetOutput(), "vtkNrrdReader"
        return read_nrrd_numpy(path, fields, offset), "numpy->vtkImageData"
    raise SystemExit(f"vtk_peer: {path}: unsupported volume format")


def smp(threads):
    vtkSMPTools.Initialize(threads)
    return {"smp_backend": vtkSMPTools.GetBackend(), "smp_threads": vtkSMPTools.GetEstimatedNumberOfThreads()}


def flying_edges(image, iso):
    fe = vtkFlyingEdges3D()
    fe.SetInputData(image)
    fe.SetValue(0, iso)
    # The defaults, stated: normals (from the gradient, for shading), no gradients, scalars on.
    fe.ComputeNormalsOn()
    fe.ComputeGradientsOff()
    t0 = time.perf_counter()
    fe.Update()
    return fe, time.perf_counter() - t0


def first_image_once(args):
    """One run in this process: read, Flying Edges, first frame rendered, read back, written."""
    from vtkmodules.vtkRenderingCore import (vtkActor, vtkPolyDataMapper, vtkRenderWindow, vtkRenderer,
                                             vtkWindowToImageFilter)
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (the OpenGL2 object factory)
    info = {"import_s": IMPORT_S, "vtk_version": vtkVersion.GetVTKVersion(), **smp(args.threads)}
    t0 = time.perf_counter()
    image, info["reader"] = read_volume(args.volume)
    t1 = time.perf_counter()
    fe, info["fe_s"] = flying_edges(image, args.iso)
    t2 = time.perf_counter()
    mapper = vtkPolyDataMapper()
    mapper.SetInputConnection(fe.GetOutputPort())
    mapper.ScalarVisibilityOff()
    actor = vtkActor()
    actor.SetMapper(mapper)
    actor.GetProperty().SetColor(0.95, 0.93, 0.85)
    renderer = vtkRenderer()
    renderer.AddActor(actor)
    renderer.SetBackground(0.31, 0.31, 0.35)
    window = vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(args.size, args.size)
    window.AddRenderer(renderer)
    # Seen from the front, head up, as our auto camera shows a CT: the readers keep index order with
    # positive spacings, so +y is anterior and +z superior for an LPS scan (a mirror at most).
    camera = renderer.GetActiveCamera()
    camera.SetFocalPoint(0, 0, 0)
    camera.SetPosition(0, 1, 0)
    camera.SetViewUp(0, 0, 1)
    renderer.ResetCamera()
    camera.Azimuth(args.azimuth)
    camera.Elevation(args.elevation)
    camera.OrthogonalizeViewUp()
    renderer.ResetCameraClippingRange()
    window.Render()
    t3 = time.perf_counter()
    grab = vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.Update()
    writer = vtkPNGWriter()
    writer.SetFileName(args.png)
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()
    t4 = time.perf_counter()
    caps = window.ReportCapabilities() or ""
    gl = {k: (re.search(rf"OpenGL {k} string:\s*(.*)", caps) or [None, ""])[1].strip()
          for k in ("vendor", "renderer", "version")}
    polys = fe.GetOutput()
    info.update({"read_s": t1 - t0, "render_s": t3 - t2, "readback_write_s": t4 - t3,
                 "first_image_s": t4 - t0, "triangles": polys.GetNumberOfPolys(),
                 "points": polys.GetNumberOfPoints(), "window_class": window.GetClassName(),
                 "rendering_backend": window.GetRenderingBackend(), "gl_vendor": gl["vendor"],
                 "gl_renderer": gl["renderer"], "gl_version": gl["version"], "png": args.png,
                 "dims": list(image.GetDimensions()), "scalar_type": image.GetScalarTypeAsString()})
    window.Finalize()
    return info


class Xvfb:
    """An Xvfb of our own (stopped by its pid on exit), so the renders never reach a real GPU."""

    def __enter__(self):
        read_fd, write_fd = os.pipe()
        self.proc = subprocess.Popen(["Xvfb", "-displayfd", str(write_fd), "-screen", "0", "1280x1280x24",
                                      "-nolisten", "tcp", "-noreset"], pass_fds=(write_fd,),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(write_fd)
        with os.fdopen(read_fd) as f:
            number = f.readline().strip()
        if not number:
            self.proc.kill()
            raise SystemExit("vtk_peer: Xvfb did not start (apt-get install xvfb)")
        self.display = f":{number}"
        return self

    def __exit__(self, *exc):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def median_of(runs, keys):
    return {k: statistics.median(r[k] for r in runs) for k in keys}


def first_image(args):
    env = dict(os.environ, LIBGL_ALWAYS_SOFTWARE="1", GALLIUM_DRIVER="llvmpipe",
               LP_NUM_THREADS=str(args.threads))
    runs = []
    with Xvfb() as x:
        env["DISPLAY"] = x.display
        for i in range(args.runs):
            cmd = [sys.executable, os.path.abspath(__file__), "_first-image-once", args.volume, "--iso", str(args.iso),
                   "--size", str(args.size), "--threads", str(args.threads), "--png", args.png,
                   "--azimuth", str(args.azimuth), "--elevation", str(args.elevation)]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                raise SystemExit(f"vtk_peer: run {i + 1} failed:\n{proc.stderr.strip()[-2000:]}")
            run = json.loads(proc.stdout.strip().splitlines()[-1])
            run["process_wall_s"] = wall
            runs.append(run)
    keys = ["first_image_s", "read_s", "fe_s", "render_s", "readback_write_s", "import_s", "process_wall_s"]
    result = {k: v for k, v in runs[0].items() if k not in keys}
    result.update({"mode": "first-image", "volume": args.volume, "iso": args.iso, "size": args.size,
                   "threads": args.threads, "runs": len(runs), **median_of(runs, keys),
                   "per_run": [{k: r[k] for k in keys} for r in runs]})
    return result


def fe_only(args):
    info = {"mode": "fe", "volume": args.volume, "iso": args.iso, "threads": args.threads,
            "vtk_version": vtkVersion.GetVTKVersion(), **smp(args.threads)}
    t0 = time.perf_counter()
    image, info["reader"] = read_volume(args.volume)
    info["read_s"] = time.perf_counter() - t0
    times = []
    for _ in range(args.runs):
        fe, seconds = flying_edges(image, args.iso)
        times.append(seconds)
        info["triangles"] = fe.GetOutput().GetNumberOfPolys()
        info["points"] = fe.GetOutput().GetNumberOfPoints()
        del fe
    info.update({"runs": len(times), "fe_s": statistics.median(times), "fe_per_run_s": times,
                 "dims": list(image.GetDimensions()), "scalar_type": image.GetScalarTypeAsString()})
    return info


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["first-image", "fe", "_first-image-once"])
    ap.add_argument("volume")
    ap.add_argument("--iso", type=float, required=True)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--png", default="vtk_first_image.png")
    ap.add_argument("--azimuth", type=float, default=20)
    ap.add_argument("--elevation", type=float, default=15)
    ap.add_argument("--json", help="also write the result here")
    args = ap.parse_args()
    if args.mode == "_first-image-once":
        result = first_image_once(args)
    elif args.mode == "first-image":
        result = first_image(args)
    else:
        result = fe_only(args)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
