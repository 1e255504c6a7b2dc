#!/usr/bin/env python3
"""Turns the CSVs of `cezanne bench` into PNG plots and text summaries.

    python3 results/plot.py [DIR]      (default: results/bench)

Writes into DIR:
  tradeoff_<scene>.png   time against error, log-log, ray tracer and raster on one
                         panel per projection (top row: id mismatch, bottom row:
                         mean relative depth error); the crossover in each title
  baseline.png           each projection's time over perspective's (tol 0.05)
  embree.png             cezanne's primary visibility against bare Embree loops
  scaling_pixels.png, scaling_triangles.png   when those CSVs are there
  crossover.txt          where the two methods' time-error frontiers cross
  summary.txt            the headline figures (paint_bench.csv, if there, too)
Needs matplotlib (Debian: python3-matplotlib); uses the Agg backend, no display.
"""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLORS = {"trace": "#1f77b4", "raster": "#d95f02", "reference": "#555555"}


def read(path):
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def frontier(points):
    """Best time reaching error <= e: [(error, time)] sorted by error, each time
    the smallest of the runs with that error or less."""
    pts = sorted((e, t) for e, t in points if not math.isnan(e) and not math.isnan(t))
    return [(e, min(t for ee, t in pts if ee <= e)) for e, _ in pts]


def time_at(front, e):
    """Time to reach error e on a frontier, None if the method never gets there."""
    ts = [t for ee, t in front if ee <= e]
    return min(ts) if ts else None


def crossover(trace_pts, raster_pts, floor):
    """Compares the two frontiers on a log grid of errors. Returns (text, list of
    crossing errors)."""
    ft, fr = frontier(trace_pts), frontier(raster_pts)
    if not ft or not fr:
        return "no data", []
    errs = sorted({max(e, floor) for e, _ in ft + fr})
    lo, hi = errs[0], errs[-1]
    if hi <= lo:
        hi = lo * 10
    grid = [lo * (hi / lo) ** (k / 200.0) for k in range(201)]
    state, crossings, spans = None, [], []
    for e in grid:
        a, b = time_at(ft, e), time_at(fr, e)
        if a is None and b is None:
            s = None
        elif b is None:
            s = "trace"  # only the tracer reaches this error
        elif a is None:
            s = "raster"
        else:
            s = "trace" if a < b else "raster"
        if s != state:
            if state is not None and s is not None:
                crossings.append(e)
            spans.append([s, e, e])
            state = s
        else:
            spans[-1][2] = e
    parts = []
    for s, a, b in spans:
        if s is None:
            continue
        parts.append("%s faster for error %.3g..%.3g" % (s, a, b))
    return "; ".join(parts), crossings


def fmt_cross(c):
    if not c:
        return "no crossover"
    return "crossover at " + ", ".join("%.2g" % x for x in c)


def tradeoff_plots(d, sweep, out_lines):
    scenes = list(dict.fromkeys(r["scene"] for r in sweep))
    for scene in scenes:
        rows = [r for r in sweep if r["scene"] == scene]
        projs = list(dict.fromkeys(r["projection"] for r in rows))
        W, H = int(rows[0]["width"]), int(rows[0]["height"])
        floor_id = 0.5 / (W * H)
        fig, axes = plt.subplots(2, len(projs), figsize=(3.2 * len(projs), 6.4), squeeze=False)
        for col, proj in enumerate(projs):
            pr = [r for r in rows if r["projection"] == proj and r["status"] == "ok"]
            for row, (key, label, floor) in enumerate(
                [("id_mismatch", "id mismatch (fraction)", floor_id),
                 ("depth_rel_err_mean", "mean rel. depth error", 1e-9)]):
                ax = axes[row][col]
                pts = {}
                for method in ("trace", "raster"):
                    mr = sorted((r for r in pr if r["method"] == method), key=lambda r: -num(r["tol_px"]))
                    if not mr:
                        continue
                    xs = [max(num(r[key]), floor) for r in mr]
                    ys = [num(r["seconds"]) for r in mr]
                    pts[method] = list(zip([num(r[key]) for r in mr], ys))
                    ax.plot(xs, ys, "o-" if method == "trace" else "s--", color=COLORS[method],
                            label=method, ms=4)
                    for x, y, r in zip(xs, ys, mr):
                        ax.annotate("%g" % num(r["tol_px"]), (x, y), fontsize=6,
                                    xytext=(2, 2), textcoords="offset points")
                ax.set_xscale("log")
                ax.set_yscale("log")
                ax.grid(True, which="both", alpha=0.3)
                if col == 0:
                    ax.set_ylabel("seconds")
                ax.set_xlabel(label, fontsize=8)
                title = proj
                if "trace" in pts and "raster" in pts:
                    text, cr = crossover(pts["trace"], pts["raster"], floor)
                    title += "\n" + fmt_cross(cr)
                    out_lines.append("%s / %s / %s: %s; %s" % (scene, proj, key, fmt_cross(cr), text))
                ax.set_title(title, fontsize=8)
                if row == 0 and col == 0:
                    ax.legend(fontsize=7)
        fig.suptitle("%s: time against error (%dx%d, 1 spp; labels: tol px; an error of 0 is drawn "
                     "at %.1g (id) or 1e-9 (depth))" % (scene, W, H, floor_id), fontsize=10)
        fig.tight_layout()
        fig.savefig(os.path.join(d, "tradeoff_%s.png" % scene), dpi=72)
        plt.close(fig)


def summary_plot(d, sweep):
    """The main plot: per scene, time against the measured reprojection error
    |T(P) - X| (pixels, mean over hit pixels), every projection, both methods."""
    scenes = list(dict.fromkeys(r["scene"] for r in sweep))
    projs = list(dict.fromkeys(r["projection"] for r in sweep))
    cmap = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 4.2), squeeze=False)
    for k, scene in enumerate(scenes):
        ax = axes[0][k]
        for c, proj in enumerate(projs):
            for method, style in (("trace", "o-"), ("raster", "s--")):
                rr = sorted((r for r in sweep if (r["scene"], r["projection"], r["method"]) ==
                             (scene, proj, method) and r["status"] == "ok"), key=lambda r: -num(r["tol_px"]))
                if rr:
                    ax.plot([max(num(r["reproj_px_mean"]), 1e-6) for r in rr], [num(r["seconds"]) for r in rr],
                            style, color=cmap(c), ms=3, lw=1, label="%s %s" % (proj, method))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel("mean reprojection error |T(P) - X| (px)")
        if k == 0:
            ax.set_ylabel("seconds")
        tris = max(int(num(r["scene_triangles"])) for r in sweep if r["scene"] == scene)
        sph = max(int(num(r["scene_spheres"])) for r in sweep if r["scene"] == scene)
        ax.set_title("%s (%d triangles, %d spheres)" % (scene, tris, sph), fontsize=9)
    axes[0][0].legend(fontsize=6, ncol=2)
    r0 = sweep[0]
    fig.suptitle("Ray tracer (solid) against raster (dashed), tol 1 .. 0.01 px, %sx%s, 1 spp, %s threads"
                 % (r0["width"], r0["height"], r0["threads"]), fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(d, "tradeoff_summary.png"), dpi=72)
    plt.close(fig)


def px_crossovers(sweep, out_lines):
    """Crossover with the error in pixels: the measured reprojection |T(P) - X|."""
    keys = list(dict.fromkeys((r["scene"], r["projection"]) for r in sweep))
    for scene, proj in keys:
        pr = [r for r in sweep if r["scene"] == scene and r["projection"] == proj and r["status"] == "ok"]
        pts = {m: [(num(r["reproj_px_mean"]), num(r["seconds"])) for r in pr if r["method"] == m]
               for m in ("trace", "raster")}
        if pts["trace"] and pts["raster"]:
            text, cr = crossover(pts["trace"], pts["raster"], 1e-6)
            out_lines.append("%s / %s / reproj_px_mean: %s; %s" % (scene, proj, fmt_cross(cr), text))


def equal_tol_table(sweep):
    lines = ["raster time / trace time at equal tol (> 1: the tracer is faster)"]
    keys = list(dict.fromkeys((r["scene"], r["projection"]) for r in sweep))
    tols = sorted({num(r["tol_px"]) for r in sweep if r["method"] == "trace"}, reverse=True)
    lines.append("%-12s %-12s " % ("scene", "projection") + " ".join("%8g" % t for t in tols))
    for scene, proj in keys:
        cells = []
        for t in tols:
            tr = [num(r["seconds"]) for r in sweep if (r["scene"], r["projection"], r["method"]) ==
                  (scene, proj, "trace") and num(r["tol_px"]) == t]
            ra = [num(r["seconds"]) for r in sweep if (r["scene"], r["projection"], r["method"]) ==
                  (scene, proj, "raster") and num(r["tol_px"]) == t]
            cells.append("%8.2f" % (ra[0] / tr[0]) if tr and ra and tr[0] > 0 else "%8s" % "-")
        lines.append("%-12s %-12s " % (scene, proj) + " ".join(cells))
    return lines


def baseline_plot(d, base, lines):
    if not base:
        return
    scenes = list(dict.fromkeys(r["scene"] for r in base))
    projs = list(dict.fromkeys(r["projection"] for r in base))
    fig, ax = plt.subplots(figsize=(9, 4))
    w = 0.8 / len(projs)
    for k, proj in enumerate(projs):
        ys = []
        for s in scenes:
            r = [x for x in base if x["scene"] == s and x["projection"] == proj]
            ys.append(num(r[0]["ratio_to_perspective"]) if r else math.nan)
        xs = [i + (k - (len(projs) - 1) / 2) * w for i in range(len(scenes))]
        ax.bar(xs, ys, w, label=proj)
        for x, y in zip(xs, ys):
            ax.text(x, y, "%.2f" % y, ha="center", va="bottom", fontsize=6)
    ax.axhline(1.1, color="k", ls=":", lw=0.8)
    ax.axhline(1.5, color="k", ls="--", lw=0.8)
    ax.text(len(scenes) - 0.5, 1.1, "1.1x (straight)", fontsize=7, va="bottom", ha="right")
    ax.text(len(scenes) - 0.5, 1.5, "1.5x (bent)", fontsize=7, va="bottom", ha="right")
    ax.set_xticks(range(len(scenes)))
    ax.set_xticklabels(scenes)
    ax.set_yscale("log")
    ax.set_ylabel("time / perspective time")
    r0 = base[0]
    ax.set_title("Each projection's time over perspective's (%sx%s, %s spp, %s threads, tol %s px, shaded)"
                 % (r0["width"], r0["height"], r0["spp"], r0["threads"], r0["tol_px"]), fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(os.path.join(d, "baseline.png"), dpi=80)
    plt.close(fig)
    lines.append("Ratio to perspective (shaded / visibility only), tol %s px:" % r0["tol_px"])
    for s in scenes:
        cells = []
        for proj in projs:
            r = [x for x in base if x["scene"] == s and x["projection"] == proj]
            if r:
                cells.append("%s %.2f/%.2f (%.1f chords)" % (proj, num(r[0]["ratio_to_perspective"]),
                                                          num(r[0]["ratio_visibility"]),
                                                          num(r[0]["chords_per_ray"])))
        lines.append("  %-12s " % s + ", ".join(cells))


def embree_plot(d, emb, lines):
    if not emb:
        return
    scenes = [r["scene"] for r in emb]
    series = [("cezanne visibility", "cezanne_visibility_s"),
              ("bare rtcIntersect16, cezanne's two-level scene", "bare16_two_level_s"),
              ("bare rtcIntersect8", "bare8_s"),
              ("bare rtcIntersect1", "bare1_s"), ("rtcIntersect1 via EmbreeScene", "embree_scene_rtc1_s")]
    fig, ax = plt.subplots(figsize=(8, 4))
    w = 0.8 / len(series)
    for k, (label, key) in enumerate(series):
        ys = [num(r["bare16_s"]) / num(r[key]) for r in emb]
        xs = [i + (k - (len(series) - 1) / 2) * w for i in range(len(scenes))]
        ax.bar(xs, ys, w, label=label)
        for x, y in zip(xs, ys):
            ax.text(x, y, "%.2f" % y, ha="center", va="bottom", fontsize=6)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(0.8, color="k", ls="--", lw=0.8)
    ax.text(len(scenes) - 0.5, 0.8, "target 0.8", fontsize=7, va="bottom", ha="right")
    ax.set_xticks(range(len(scenes)))
    ax.set_xticklabels(scenes)
    ax.set_ylabel("throughput / bare rtcIntersect16")
    r0 = emb[0]
    ax.set_title("Primary visibility against a bare Embree 16-wide packet loop (%sx%s, %s threads)"
                 % (r0["width"], r0["height"], r0["threads"]), fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(d, "embree.png"), dpi=80)
    plt.close(fig)
    lines.append("cezanne visibility throughput / bare rtcIntersect16 over the flat scene, and over the faster of the "
                 "flat and cezanne's two-level scene (and Mrays/s):")
    for r in emb:
        mp = num(r["width"]) * num(r["height"]) / 1e6
        lines.append("  %-12s %.3f / %.3f  (cezanne %.2f, bare16 %.2f flat, %.2f two-level, bare1 %.2f, "
                     "via EmbreeScene %.2f Mrays/s; ids agree %.4f; native ray16 %s)" % (
                         r["scene"], num(r["cezanne_throughput_over_bare16"]),
                         num(r["cezanne_throughput_over_best_bare16"]), num(r["cezanne_mrays_per_s"]),
                         num(r["bare16_mrays_per_s"]), mp / num(r["bare16_two_level_s"]),
                         num(r["width"]) * num(r["height"]) / 1e6 / num(r["bare1_s"]),
                         num(r["width"]) * num(r["height"]) / 1e6 / num(r["embree_scene_rtc1_s"]),
                         num(r["id_agreement"]), r["native_ray16"]))


def scaling_plots(d, pix, tri, sub, lines):
    if pix:
        fig, ax = plt.subplots(figsize=(6, 4))
        for key in dict.fromkeys((r["projection"], r["method"]) for r in pix):
            rr = [r for r in pix if (r["projection"], r["method"]) == key]
            ax.plot([num(r["megapixels"]) for r in rr], [num(r["seconds"]) for r in rr], "o-",
                    label="%s %s" % key)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel("megapixels")
        ax.set_ylabel("seconds")
        ax.set_title("Time against pixel count (%s, %s threads)" % (pix[0]["scene"], pix[0]["threads"]),
                     fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(d, "scaling_pixels.png"), dpi=80)
        plt.close(fig)
        lines.append("Seconds per megapixel (%s):" % pix[0]["scene"])
        for key in dict.fromkeys((r["projection"], r["method"]) for r in pix):
            rr = [r for r in pix if (r["projection"], r["method"]) == key]
            lines.append("  %-11s %-6s " % key + ", ".join(
                "%.2g MP %.3f" % (num(r["megapixels"]), num(r["seconds_per_megapixel"])) for r in rr))
    if tri:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        n = [num(r["triangles"]) for r in tri]
        for key, label in [("trace_perspective_s", "trace perspective"), ("trace_inverse_s", "trace inverse"),
                           ("raster_perspective_s", "raster perspective"), ("embree_build_s", "Embree build")]:
            a1.plot(n, [num(r[key]) for r in tri], "o-", label=label)
        a1.set_xscale("log")
        a1.set_yscale("log")
        a1.grid(True, which="both", alpha=0.3)
        a1.set_xlabel("triangles")
        a1.set_ylabel("seconds")
        a1.set_title("Time against triangles (%sx%s)" % (tri[0]["width"], tri[0]["height"]), fontsize=9)
        a1.legend(fontsize=7)
        for key, label in [("embree_bytes", "EmbreeScene::memoryBytes"), ("rss_scene_bytes", "RSS growth of the scene"),
                           ("peak_rss_after_raster_bytes", "peak RSS (getrusage)")]:
            a2.plot(n, [num(r[key]) / 1e6 for r in tri], "o-", label=label)
        a2.set_xscale("log")
        a2.set_yscale("log")
        a2.grid(True, which="both", alpha=0.3)
        a2.set_xlabel("triangles")
        a2.set_ylabel("MB")
        a2.set_title("Memory against triangles", fontsize=9)
        a2.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(d, "scaling_triangles.png"), dpi=80)
        plt.close(fig)
        lines.append("Triangles: " + "; ".join(
            "%d: build %.2f s, Embree %.0f B/tri, trace %.3f s, raster %.3f s" % (
                num(r["triangles"]), num(r["embree_build_s"]), num(r["embree_bytes"]) / num(r["triangles"]),
                num(r["trace_perspective_s"]), num(r["raster_perspective_s"])) for r in tri))
    if sub:
        lines.append("Subsets (4 over 1, same geometry): " + ", ".join(
            "%s %s x%.2f" % (r["scene"], r["projection"], num(r["ratio_to_one_subset"]))
            for r in sub if r["subsets"] == "4"))


def benchmark_rows(d, name):
    """The rows of a Google Benchmark CSV in d (after its context lines), or []."""
    path = os.path.join(d, name)
    if not os.path.exists(path):
        return []
    with open(path) as f:
        text = f.read().splitlines()
    start = next((i for i, l in enumerate(text) if l.startswith("name,")), None)
    return [] if start is None else list(csv.DictReader(text[start:]))


def micro_summary(d, lines):
    """ns per call from bench/projection_bench.cpp's CSV (Google Benchmark)."""
    rows = benchmark_rows(d, "projection_bench.csv")
    if not rows:
        return
    table = {}
    for r in rows:
        fn, _, case = r["name"].partition("/")
        table.setdefault(case, {})[fn] = num(r.get("ns_per_call")) * 1e9
    lines.append("ns per call (bench/projection_bench.cpp; central: n = -1, C = 0; general: "
                 "n = [1,0,-1,-1], curved C):")
    lines.append("  %-18s %9s %9s %9s" % ("surface_case", "forward", "inverse", "detJ"))
    for case, v in table.items():
        lines.append("  %-18s %9.1f %9.1f %9.1f" % (case, v.get("forward", math.nan),
                                                    v.get("inverse", math.nan), v.get("detJ", math.nan)))


def paint_summary(d, lines):
    """Seconds per megapixel and strokes per layer from bench/paint_bench.cpp."""
    best = {}
    for r in benchmark_rows(d, "paint_bench.csv"):
        name = r["name"]
        if not name.startswith("paintStyle/") or name.endswith(("_mean", "_median", "_stddev", "_cv")):
            continue
        style = name.split("/")[1]
        s_mp = num(r.get("s_per_MP"))
        if style not in best or s_mp < best[style][0]:
            layers = [num(r.get("strokes_L%d" % k)) for k in range(4)]
            best[style] = (s_mp, num(r.get("cpu_s_per_MP")), num(r.get("threads")),
                           [int(v) for v in layers if not math.isnan(v)])
    if not best:
        return
    lines.append("Paint, 1920x1080 synthetic render (bench/paint_bench.cpp; best of the repetitions):")
    for style, (s_mp, cpu, threads, layers) in best.items():
        lines.append("  %-14s %.2f s/MP wall, %.2f CPU-s/MP, %d threads, strokes per layer %s"
                     % (style, s_mp, cpu, int(threads) if not math.isnan(threads) else 0,
                        " / ".join(str(v) for v in layers)))


def main():
    d = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench")
    sweep = read(os.path.join(d, "sweep.csv"))
    cross_lines = []
    summary = []
    if sweep:
        tradeoff_plots(d, sweep, cross_lines)
        summary_plot(d, sweep)
        px_crossovers(sweep, cross_lines)
        cross_lines.append("")
        cross_lines.extend(equal_tol_table(sweep))
    cc = read(os.path.join(d, "crosscheck.csv"))
    if cc:
        cross_lines.append("")
        cross_lines.append("Reference (render tol %s) against raster at its finest tol:" % cc[0]["reference_tol_px"])
        for r in cc:
            cross_lines.append("  %-12s %-12s raster tol %-6s id mismatch %.5f (near silhouettes %.2f), "
                               "depth err mean %.2e max %.2e" % (
                                   r["scene"], r["projection"], r["raster_tol_px"], num(r["id_mismatch"]),
                                   num(r["id_mismatch_near_silhouette"]), num(r["depth_rel_err_mean"]),
                                   num(r["depth_rel_err_max"])))
    if cross_lines:
        with open(os.path.join(d, "crossover.txt"), "w") as f:
            f.write("Time-error frontiers of the ray tracer and the raster: for each error, the\n"
                    "fastest run of each method that reaches it; where the faster method changes\n"
                    "is the crossover.\n\n")
            f.write("\n".join(cross_lines) + "\n")
    baseline_plot(d, read(os.path.join(d, "baseline.csv")), summary)
    embree_plot(d, read(os.path.join(d, "embree.csv")), summary)
    scaling_plots(d, read(os.path.join(d, "scaling_pixels.csv")), read(os.path.join(d, "scaling_triangles.csv")),
                  read(os.path.join(d, "scaling_subsets.csv")), summary)
    micro_summary(d, summary)
    paint_summary(d, summary)
    machine = read(os.path.join(d, "machine.csv"))
    if machine:
        summary.insert(0, "Machine: " + ", ".join("%s=%s" % (r["key"], r["value"]) for r in machine))
    with open(os.path.join(d, "summary.txt"), "w") as f:
        f.write("\n".join(summary) + "\n")
    print("plot.py: wrote plots and summaries into %s" % d)


if __name__ == "__main__":
    main()
