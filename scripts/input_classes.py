#!/usr/bin/env python3
"""The table of bad-input classes: each case of tests/bad_input/cases.txt put in its
class by its name, with the count tried and the count the binary now handles (exit
code, one matching message line, outputs untouched), as tests/bad_input_test.cpp
judges them.

    scripts/input_classes.py [--tests build/cezanne_tests] [--before OLD/cezanne]
                             [--write docs/limits.md]

Without --tests it only counts the cases (handled is then left blank). With --write
it replaces the table between the "input-classes" markers of that file.
"""
import argparse
import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
CASES = ROOT / "tests" / "bad_input" / "cases.txt"

# (class, what it covers, name pattern); the first pattern that matches wins.
CLASSES = [
    ("nesting", "deep headers, dotted keys, arrays, inline tables (the parser's stack)", r"^deep_"),
    ("copies", "repeat and object counts against max_instances", r"^(repeat_billion|repeat_cumulative|too_many_objects)"),
    ("memory", "image, samples and tessellation against max_memory_gb, from the scene or the command line",
     r"^(image_memory|ellipsoid_segments|cli_\w+_memory|cli_raster_tol_tiny|raster_tol_)"),
    ("limits", "the [limits] table's own values", r"^limits_"),
    ("camera", "eye, look_at, up, near_clip and the depth range", r"^(near_clip|eye_|look_at|up_|depth_range)"),
    ("lights and environment", "area lights, occlusion, the pixel filter, environment maps (NaN, huge, not EXR)",
     r"^(env_map_|rect_|filter_|occlusion_)"),
    ("scene values", "numbers, names, shapes, transforms, projections, materials, lights",
     r"^(width|height|spp|seed|background|fov|material|projection|shape|box|radius|scale|rotate|repeat_|"
     r"window|skew|n_|center|bezier|surface|preset|layer|light|mirror)"),
    ("scene file", "TOML syntax, missing or mistyped tables, empty, binary, unreadable scene files",
     r"^(toml_|camera_missing|image_array|material_table|empty|binary_garbage|cli_scene_)"),
    ("mesh files", "OBJ, PLY, glTF: missing, not a file, malformed, huge counts, bad indices, NaN",
     r"^mesh_"),
    ("EXR inputs", "paint and compare inputs: not EXR, truncated, huge, NaN, bad ids, hostile headers",
     r"^exr_"),
    ("outputs", "output names and folders (nothing written, nothing lost)", r"^out_"),
    ("command line", "unknown commands and options, numbers: NaN, ranges, not numbers",
     r"^(cli_|sweep_|edit_|warp_|stmap_)"),
]


def read_cases():
    cases = []
    for n, line in enumerate(CASES.read_text().splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cases.append((n, s.split(" | ", 1)[0].strip()))
    return cases


def classify(name):
    for cls, _, pat in CLASSES:
        if re.search(pat, name):
            return cls
    return "other"


def failed_cases(tests, binary=None):
    """Names of the cases the bad-input test reports failing (run against `binary`)."""
    env = dict(os.environ)
    if binary:
        env["CZ_BAD_INPUT_BINARY"] = str(pathlib.Path(binary).resolve())
    r = subprocess.run([tests, "--gtest_filter=BadInput.*"], capture_output=True, text=True, env=env)
    return set(re.findall(r"cases\.txt:\d+ (\S+)", r.stdout + r.stderr)), r.returncode


def table(cases, failed, before=None, before_name=""):
    counts = {}
    for _, name in cases:
        c = counts.setdefault(classify(name), [0, 0, 0])
        c[0] += 1
        if failed is not None and name not in failed:
            c[1] += 1
        if before is not None and name not in before:
            c[2] += 1
    head = "| class | what | tried | handled |"
    rule = "|---|---|---|---|"
    if before is not None:
        head += f" handled by {before_name} |"
        rule += "---|"
    rows = [head, rule]
    order = [c for c, _, _ in CLASSES] + ["other"]
    what = {c: w for c, w, _ in CLASSES}
    total = [0, 0, 0]

    def row(cls, text, n):
        r = f"| {cls} | {text} | {n[0]} | {n[1] if failed is not None else ''} |"
        return r + (f" {n[2]} |" if before is not None else "")

    for cls in order:
        if cls in counts:
            total = [t + c for t, c in zip(total, counts[cls])]
            rows.append(row(cls, what.get(cls, ""), counts[cls]))
    rows.append(row("all", "", total))
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tests", help="the cezanne_tests binary, to count what is handled")
    ap.add_argument("--before", help="another cezanne binary (an earlier build): a column of what it handles")
    ap.add_argument("--before-name", default="the earlier build", help="that column's name")
    ap.add_argument("--write", help="a Markdown file whose input-classes table to replace")
    a = ap.parse_args()
    cases = read_cases()
    failed = before = None
    if a.tests:
        failed, rc = failed_cases(a.tests)
        if rc != 0 and not failed:
            sys.exit(f"{a.tests} failed without naming a case (rc {rc})")
        if a.before:
            before, _ = failed_cases(a.tests, a.before)
    out = table(cases, failed, before, a.before_name)
    print(out)
    if a.write:
        p = pathlib.Path(a.write)
        text = p.read_text()
        new, n = re.subn(r"(<!-- input-classes -->\n)(?:.*?\n)?(<!-- /input-classes -->)",
                         lambda m: m.group(1) + out + "\n" + m.group(2), text, flags=re.S)
        if n != 1:
            sys.exit(f"{p}: expected one <!-- input-classes --> ... <!-- /input-classes --> block")
        p.write_text(new)


if __name__ == "__main__":
    main()
