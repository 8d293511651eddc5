#!/usr/bin/python3
"""Copies generated results into the README, so what it quotes is regenerated, never typed:
the tables between `<!-- BEGIN name -->` and `<!-- END name -->` markers are replaced by the files
the scripts wrote, and the figures are copied into docs/images/ (downscaled only when wider than 2000 pixels).

usage: scripts/update_readme.py paper|bench
  paper: results/paper/table.md -> README block `paper`; fig6.png, fig6_noisy.png -> docs/images/
  bench: results/bench/summary.md -> README block `bench`
"""
import os
import re
import sys

import OpenImageIO as oiio

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def replace_block(name, text):
    path = os.path.join(ROOT, "README.md")
    readme = open(path).read()
    pattern = re.compile(rf"(<!-- BEGIN {name} -->\n).*?(<!-- END {name} -->)", re.S)
    if not pattern.search(readme):
        sys.exit(f"update_readme: error: README.md: no <!-- BEGIN {name} --> block")
    readme = pattern.sub(lambda m: m.group(1) + text.rstrip() + "\n" + m.group(2), readme)
    open(path, "w").write(readme)


def copy_image(src, dst, max_width):
    """Copies src to dst, downscaled to max_width when wider (the figures are composed at the size
    they are shown, so their zoomed crops keep every pixel)."""
    buf = oiio.ImageBuf(src)
    spec = buf.spec()
    if spec.width > max_width:
        height = round(spec.height * max_width / spec.width)
        buf = oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, max_width, 0, height, 0, 1, 0, spec.nchannels))
    if not buf.write(dst):
        sys.exit(f"update_readme: error: {dst}: {buf.geterror()}")


def main():
    what = sys.argv[1] if len(sys.argv) > 1 else ""
    os.makedirs(os.path.join(ROOT, "docs", "images"), exist_ok=True)
    if what == "paper":
        table = open(os.path.join(ROOT, "results", "paper", "table.md")).read()
        for name in ("fig6", "fig6_noisy"):
            copy_image(os.path.join(ROOT, "results", "paper", f"{name}.png"),
                       os.path.join(ROOT, "docs", "images", f"{name}.png"), 2000)
        replace_block("paper", table)
    elif what == "bench":
        summary = open(os.path.join(ROOT, "results", "bench", "summary.md")).read()
        summary = summary.replace("# Benchmark summary", "").strip()
        summary = re.sub(r"^## ", "#### ", summary, flags=re.M)
        replace_block("bench", summary)
    else:
        sys.exit(__doc__)
    print(f"update_readme: README.md updated from results/{what}")


if __name__ == "__main__":
    main()
