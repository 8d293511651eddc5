#!/usr/bin/env python3
"""Keeps the stage layout of docs/architecture.md true by reading the includes.

    layout_test.py [ROOT]       check the tree at ROOT (default: the repository of this script)
    layout_test.py --self-test  check that small trees with forbidden edges fail and a clean one passes

Every `#include "..."` in include/, src/, python/ and tests/ is resolved to a file of the tree
(`"isospline/..."` against include/, `"x.h"` against the including file's folder, then tests/ and
include/) and both ends are mapped to their stage by folder. It fails, naming file, line and
from-stage -> to-stage, on:
  - an include from a lower stage to a higher one (STAGES below; a subfolder such as volume/itk or
    mesh/cgal has its parent's rank);
  - an include cycle between stage folders (possible only between folders of the same rank, such
    as volume and volume/itk, or through an allow-listed edge);
  - a front end (FRONT_ENDS) including another front end, or a library file including a front end;
  - a public header under include/ including a private file under src/;
  - a test under tests/<stage>/ including a front end (tests/<front end>/ may include its own);
  - a source file outside the stage folders (include/isospline/<stage>/, src/<stage or front end>/,
    tests/<stage, front end or TEST_FOLDERS>/), or an `"isospline/..."` include naming no file.
Only the standard library is used: ctest runs it with /usr/bin/python3.
"""

import os
import re
import sys
import tempfile

# The stage order of the library, lowest first: a stage may include its own and lower stages only.
# Keep in step with the table in docs/architecture.md.
STAGES = [
    "core",    # math, errors, checks, progress: depends on nothing of ours
    "volume",  # samples on a grid, readers and writers, generators, statistics (itk/: ITK/GDCM)
    "field",   # kernels, prefilter, the spline field, per-cell bounds
    "mesh",    # marching cubes, triangle meshes, implicit distances (cgal/: CGAL)
    "trace",   # root finding, cell boxes, Embree geometry and scenes, grid traversals
    "scene",   # the scene description and its JSON
    "render",  # camera, surface hits, shading, film, the renderer (the API a front end holds)
]
# Front ends sit above every stage: each may include any stage, and no other front end.
# Key: the folder relative to the repository; value: the front end's name.
FRONT_ENDS = {
    "src/cmd": "cmd",
    "src/view": "view",
    "src/mpi": "mpi",
    "python": "python",
}
# The sanctioned edges between front ends: the `isospline` executable's main() registers the
# viewer's subcommand (`isospline view`), so src/cmd/main.cpp may include the viewer's registration
# header, and nothing else of src/view; no other file of src/cmd may include src/view at all. The
# MPI front end's main file may include the render command's option header, and nothing else.
# (from file, included file), both repository-relative.
FRONT_END_ENTRY_POINTS = {
    ("src/cmd/main.cpp", "src/view/view_command.h"),
    # isospline-mpi takes exactly the render command's options: it registers them from the render
    # command's option header instead of spelling them a second time.
    ("src/mpi/mpi_render.cpp", "src/cmd/render_options.h"),
}
# Folders of tests/ that are neither a stage nor a front end: helpers, harnesses and data.
TEST_FOLDERS = ["support", "fuzz", "bench", "golden"]

SOURCE_SUFFIXES = (".h", ".hpp", ".hh", ".inl", ".c", ".cc", ".cpp", ".cxx")
INCLUDE_RE = re.compile(r'^\s*#\s*include\s*"([^"]+)"')

# Known violations, each with the reason it is tolerated: none. An entry is a debt to pay
# (including file, included file as written, why it is here).
ALLOWED = []


class Node:
    """Where a file sits: its area (library, front end, test), stage and folder."""

    def __init__(self, kind, stage, folder):
        self.kind = kind      # "lib", "front", "test", or None (outside the layout)
        self.stage = stage    # stage name, front-end name, or test folder name
        self.folder = folder  # the stage folder, e.g. "volume/itk", for cycle detection

    def label(self):
        if self.kind == "lib":
            return self.folder
        if self.kind == "front":
            return "front end " + self.stage
        if self.kind == "test":
            return "tests/" + self.stage
        return "(outside the layout)"


def classify(rel):
    """Maps a repository-relative path (with '/') to a Node."""
    parts = rel.split("/")
    for folder, name in FRONT_ENDS.items():
        if rel.startswith(folder + "/"):
            return Node("front", name, name)
    if len(parts) >= 4 and parts[0] == "include" and parts[1] == "isospline" and parts[2] in STAGES:
        return Node("lib", parts[2], "/".join(parts[2:-1]))
    if len(parts) >= 3 and parts[0] == "src" and parts[1] in STAGES:
        return Node("lib", parts[1], "/".join(parts[1:-1]))
    if len(parts) >= 3 and parts[0] == "tests":
        top = parts[1]
        if top in STAGES or top in TEST_FOLDERS or top in FRONT_ENDS.values():
            return Node("test", top, "tests/" + top)
    return Node(None, None, None)


def source_files(root):
    """Every C/C++ file under include/, src/, python/ and tests/, repository-relative."""
    out = []
    for top in ("include", "src", "python", "tests"):
        base = os.path.join(root, top)
        for dirpath, dirnames, filenames in os.walk(base):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
            for name in sorted(filenames):
                if name.endswith(SOURCE_SUFFIXES):
                    out.append(os.path.relpath(os.path.join(dirpath, name), root).replace(os.sep, "/"))
    return out


def resolve(root, rel, target):
    """The repository-relative file an `#include "target"` in `rel` names, or None."""
    here = os.path.dirname(rel)
    candidates = []
    if not target.startswith("isospline/"):
        candidates.append(os.path.join(here, target))
    if rel.startswith("tests/"):
        candidates.append(os.path.join("tests", target))
    candidates.append(os.path.join("include", target))
    for c in candidates:
        c = os.path.normpath(c).replace(os.sep, "/")
        if not c.startswith("..") and os.path.isfile(os.path.join(root, c)):
            return c
    return None


def rank(node):
    return STAGES.index(node.stage)


def edge_problem(src_rel, src, dst_rel, dst):
    """Why an include from src to dst breaks the layout, or None."""
    if dst.kind is None:
        return "includes a file outside the stage folders"
    if src_rel.startswith("include/") and not dst_rel.startswith("include/"):
        return "a public header includes a private file"
    if src.kind == "lib":
        if dst.kind == "front":
            return "the library includes a front end"
        if dst.kind == "test":
            return "the library includes a test file"
        if rank(dst) > rank(src):
            return "a lower stage includes a higher one"
        return None
    if src.kind == "front":
        if dst.kind == "front" and dst.stage != src.stage and (src_rel, dst_rel) not in FRONT_END_ENTRY_POINTS:
            return "a front end includes another front end"
        if dst.kind == "test":
            return "a front end includes a test file"
        return None
    if src.kind == "test":
        if dst.kind == "front" and dst.stage != src.stage:
            return "a test of a library stage includes a front end" if src.stage in STAGES \
                else "a test includes another front end"
        return None
    return None


def find_cycles(edges):
    """Strongly connected components of more than one folder in the folder graph (Tarjan)."""
    graph = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index, low, on_stack, stack, sccs = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                sccs.append(sorted(scc))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sccs


def check(root, allowed=ALLOWED, out=sys.stdout):
    """Prints every problem of the tree at root; returns how many there are."""
    problems = []
    allowed_keys = {(a, b) for a, b, _ in allowed}
    used_allowances = set()
    folder_edges = {}  # (from folder, to folder) -> first (file, line) that makes it

    for rel in source_files(root):
        src = classify(rel)
        if src.kind is None:
            problems.append(f"{rel}: a source file outside the stage folders")
            continue
        with open(os.path.join(root, rel), encoding="utf-8", errors="replace") as f:
            lines = f.readlines()
        for lineno, line in enumerate(lines, 1):
            m = INCLUDE_RE.match(line)
            if not m:
                continue
            target = m.group(1)
            dst_rel = resolve(root, rel, target)
            if dst_rel is None:
                if target.startswith("isospline/"):
                    problems.append(f"{rel}:{lineno}: includes \"{target}\", which names no file under include/")
                continue  # a system or third-party header written with quotes
            dst = classify(dst_rel)
            why = edge_problem(rel, src, dst_rel, dst)
            if why and (rel, target) in allowed_keys:
                used_allowances.add((rel, target))
                why = None
            if why:
                problems.append(f"{rel}:{lineno}: {src.label()} -> {dst.label()}: {why} (\"{target}\")")
                continue
            if src.kind != "test" and dst.kind is not None and src.folder != dst.folder:
                folder_edges.setdefault((src.folder, dst.folder), f"{rel}:{lineno}")

    for scc in find_cycles(folder_edges.keys()):
        members = set(scc)
        witnesses = [f"{where}: {a} -> {b}" for (a, b), where in sorted(folder_edges.items())
                     if a in members and b in members]
        problems.append("include cycle between stage folders " + ", ".join(scc) + ":\n    "
                        + "\n    ".join(witnesses))

    for a, b, _ in allowed:
        if (a, b) not in used_allowances:
            problems.append(f"allow-list entry no longer needed: {a} -> \"{b}\"")
    for p in problems:
        print(p, file=out)
    return len(problems)


def write_tree(root, files):
    for rel, text in files.items():
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)


def self_test():
    """The check fails on each kind of forbidden edge and passes on a clean tree."""
    clean = {
        "include/isospline/core/math.h": "#pragma once\n",
        "include/isospline/volume/volume.h": '#include "isospline/core/math.h"\n',
        "include/isospline/volume/itk/itk_reader.h": '#include "isospline/volume/volume.h"\n',
        "include/isospline/render/renderer.h": '#include "isospline/volume/volume.h"\n',
        "src/volume/volume.cpp": '#include "isospline/volume/volume.h"\n#include "codec.h"\n',
        "src/volume/codec.h": "#pragma once\n",
        "src/cmd/main.cpp": '#include "isospline/render/renderer.h"\n#include "commands.h"\n'
                            '#include "../view/view_command.h"\n',
        "src/view/view_command.h": "#pragma once\n",
        "src/view/server.h": "#pragma once\n",
        "src/cmd/commands.h": "#pragma once\n",
        "src/cmd/render_options.h": "#pragma once\n",
        "src/mpi/mpi_render.cpp": '#include "isospline/render/renderer.h"\n#include "../cmd/render_options.h"\n',
        "tests/volume/volume_test.cpp": '#include "isospline/render/renderer.h"\n#include "support/util.h"\n',
        "tests/support/util.h": '#include "isospline/volume/volume.h"\n',
        "tests/cmd/cmd_test.cpp": '#include "../../src/cmd/commands.h"\n',
    }
    bad = {
        "upward edge": ("include/isospline/core/math.h", '#include "isospline/render/renderer.h"\n'),
        "cycle": ("include/isospline/volume/volume.h",
                  '#include "isospline/core/math.h"\n#include "isospline/volume/itk/itk_reader.h"\n'),
        "front end to front end": ("src/view/server.cpp", '#include "../cmd/commands.h"\n'),
        "cmd to view beyond main's entry point": ("src/cmd/render.cpp", '#include "../view/view_command.h"\n'),
        "main to view beyond the entry point": ("src/cmd/main.cpp", '#include "../view/server.h"\n'),
        "mpi to cmd beyond the options entry point": ("src/mpi/mpi_render.cpp", '#include "../cmd/commands.h"\n'),
        "another mpi file to the options header": ("src/mpi/mpi_world.cpp", '#include "../cmd/render_options.h"\n'),
        "library to front end": ("src/volume/volume.cpp", '#include "../cmd/commands.h"\n'),
        "public header to src": ("include/isospline/render/renderer.h", '#include "../../../src/volume/codec.h"\n'),
        "stage test to front end": ("tests/volume/volume_test.cpp", '#include "../../src/cmd/commands.h"\n'),
        "file outside the stages": ("src/misc/helper.cpp", "int x;\n"),
        "unknown stage header": ("include/isospline/util/util.h", "#pragma once\n"),
        "dangling include": ("src/cmd/main.cpp", '#include "isospline/render/nothing.h"\n'),
    }
    failures = 0
    sink = open(os.devnull, "w")
    with tempfile.TemporaryDirectory() as tmp:
        write_tree(tmp, clean)
        if check(tmp, allowed=[], out=sys.stdout) != 0:
            print("self-test: the clean tree was rejected")
            failures += 1
    for name, (rel, text) in bad.items():
        with tempfile.TemporaryDirectory() as tmp:
            write_tree(tmp, clean)
            write_tree(tmp, {rel: text})
            if check(tmp, allowed=[], out=sink) == 0:
                print(f"self-test: a tree with a {name} ({rel}) passed")
                failures += 1
    # An upward edge on the allow-list passes (one that closes no cycle).
    with tempfile.TemporaryDirectory() as tmp:
        write_tree(tmp, clean)
        write_tree(tmp, {"include/isospline/render/film.h": "#pragma once\n",
                         "src/volume/itk/itk_reader.cpp": '#include "isospline/render/film.h"\n'})
        allow = [("src/volume/itk/itk_reader.cpp", "isospline/render/film.h", "self-test")]
        if check(tmp, allowed=allow, out=sys.stdout) != 0:
            print("self-test: an allow-listed edge was still reported")
            failures += 1
    sink.close()
    print(f"layout self-test: {len(bad) + 2 - failures} of {len(bad) + 2} cases behave")
    return 1 if failures else 0


def main(argv):
    if len(argv) > 1 and argv[1] == "--self-test":
        return self_test()
    root = argv[1] if len(argv) > 1 else os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    n = check(root)
    if n:
        print(f"layout: {n} problem(s); the stage order is in docs/architecture.md")
        return 1
    print(f"layout: {len(source_files(root))} files follow the stage order")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
