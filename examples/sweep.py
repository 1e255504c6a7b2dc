#!/usr/bin/env python3
"""A 4x4 sweep of n in one process, like figure 4-2 of Levene's thesis: along x
the two near control values of n go from -1 to 1, along y the two far ones.
Writes the 16 renders as one contact sheet PNG.

    python3 examples/sweep.py [SCENE] [-o results/sweep.png] [--width 160 --height 120]
    python3 examples/sweep.py --cli   # also time 16 `cezanne render` runs of the same
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import cezanne

HERE = os.path.dirname(os.path.abspath(__file__))
VALUES = [-1.0, -1.0 / 3.0, 1.0 / 3.0, 1.0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=os.path.join(HERE, "..", "scenes", "default.toml"))
    ap.add_argument("-o", "--output", default="results/sweep.png")
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--spp", type=int, default=None)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--cli", action="store_true",
                    help="also run the same 16 renders as `cezanne render` processes and time them")
    ap.add_argument("--binary", default=os.path.join(HERE, "..", "build", "cezanne"))
    args = ap.parse_args()

    t0 = time.perf_counter()
    scene = cezanne.load(args.scene)
    proj = scene["projection"][0]  # the projection the sweep varies
    tiles = []
    for far in reversed(VALUES):  # far = +1 on the top row
        row = []
        for near in VALUES:
            proj["n"] = [near, near, far, far]
            r = scene.render(width=args.width, height=args.height, spp=args.spp,
                             threads=args.threads)
            row.append(np.array(r.rgb))  # the one copy: out of the render's buffer
        tiles.append(np.concatenate(row, axis=1))
    sheet = np.concatenate(tiles, axis=0)
    t_py = time.perf_counter() - t0
    cezanne.write_png(args.output, sheet)
    print(f"{args.output}: 4x4 sweep of {args.width}x{args.height} renders, "
          f"{t_py:.2f} s in one process")

    if args.cli:
        with tempfile.TemporaryDirectory() as tmp:
            scenes = []
            for far in reversed(VALUES):
                for near in VALUES:
                    proj["n"] = [near, near, far, far]
                    path = os.path.join(tmp, f"n_{len(scenes)}.toml")
                    with open(path, "w") as f:
                        f.write(scene.to_toml())
                    scenes.append(path)
            # Like for like: the same 16 renders in this process, each written as
            # EXR and PNG as the command line does.
            t0 = time.perf_counter()
            k = 0
            for far in reversed(VALUES):
                for near in VALUES:
                    proj["n"] = [near, near, far, far]
                    r = scene.render(width=args.width, height=args.height, spp=args.spp,
                                     threads=args.threads)
                    r.write(os.path.join(tmp, f"py_{k}.exr"))
                    k += 1
            t_write = time.perf_counter() - t0
            print(f"the same in one process, each written as EXR and PNG: {t_write:.2f} s")
            base = os.path.dirname(os.path.abspath(args.scene))
            t0 = time.perf_counter()
            for path in scenes:
                cmd = [args.binary, "render", path, "-o", path[:-5] + ".exr", "--quiet",
                       "--width", str(args.width), "--height", str(args.height)]
                if args.spp:
                    cmd += ["--spp", str(args.spp)]
                if args.threads:
                    cmd += ["--threads", str(args.threads)]
                subprocess.run(cmd, check=True, cwd=base)
            t_cli = time.perf_counter() - t0
        print(f"16 `cezanne render` processes: {t_cli:.2f} s (EXR and PNG each)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
