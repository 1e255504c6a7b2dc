#!/usr/bin/python3
"""Measures the editor (not a test: timings are noisy on a shared machine).

1. Latency, in headless Chromium: for every scene in scenes/, at 320x240 on 2
   threads, the time from an edit of n(z) (through the page's own edit path) to
   the first new frame decoded on the page: the request, validation, the render
   worker, PNG encoding, transfer and decoding. Median and p95 over EDITS edits,
   with the server's own account of that first frame (resolve, Embree build,
   fit, trace, encode) and the edit request's round trip.
2. Reuse, over the JSON API (no browser): two editors per scene at 320x240 with
   the scene's own samples and no previews, one reusing what an edit did not
   change and one (--no-reuse) building every version from scratch; the same
   edits sent to both in turn (interleaved), the server's time for the final
   frame compared: a material edit (reshaded), an object moved (geometry), and
   n(z) changed (projection).

usage: scripts/measure_editor.py [BUILD_DIR] [EDITS] [REUSE_EDITS]
       -> results/editor/latency.csv, results/editor/reuse.csv
CZ_MEASURE=latency or reuse runs one part; CZ_SCENES=a,b only those scenes (and
then writes to /tmp/ instead of results/editor/).
"""
import csv
import json
import os
import statistics
import subprocess
import sys
import time
import urllib.request

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
build = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "build")
edits = int(sys.argv[2]) if len(sys.argv) > 2 else 20
reuse_edits = int(sys.argv[3]) if len(sys.argv) > 3 else 6
binary = os.path.join(build, "cezanne")
scenes = sorted(n for n in os.listdir(os.path.join(root, "scenes")) if n.endswith(".toml"))
if os.environ.get("CZ_SCENES"):  # a comma-separated subset, for a quick look
    scenes = [n for n in scenes if n[:-5] in os.environ["CZ_SCENES"].split(",")]


def p95(xs):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]


def load():
    return " ".join(open("/proc/loadavg").read().split()[:3])


def start_editor(scene, *extra):
    ed = subprocess.Popen([binary, "edit", scene, "--port", "0", "--threads", "2", "--width", "320",
                           "--height", "240", *extra], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    url = ed.stdout.readline().strip().split(" ", 2)[2]
    return ed, url


def stop_editor(ed):
    ed.terminate()
    ed.wait(timeout=20)


def latency():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-proxy-server"):
        opts.add_argument(a)

    def wait(driver, cond, timeout=120.0):
        end = time.time() + timeout
        while time.time() < end:
            v = driver.execute_script("return " + cond)
            if v:
                return v
            time.sleep(0.002)
        raise RuntimeError("timed out: " + cond)

    rows = []
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    try:
        for name in scenes:
            ed, url = start_editor(os.path.join(root, "scenes", name))
            try:
                driver.get(url)
                wait(driver, "window.cz && cz.scene && cz.frame && cz.frame.final")
                # The transform window's fetch, once, before timing (as an idle user's page would).
                wait(driver, "cz.warpVersion === cz.scene.version")
                got = []
                for k in range(edits):
                    n = driver.execute_script("return cz.scene.projections[0].n.slice()")
                    n[1] = round(n[1] + (0.05 if k % 2 == 0 else -0.05), 6)
                    driver.execute_script("cz.latencies = []; cz.edit({'projection.0.n': arguments[0]})", n)
                    got.append(wait(driver, "cz.latencies.length && cz.latencies[0]"))
                    # Let it refine to the final frame before the next edit (an idle user).
                    wait(driver, "!cz.inFlight && cz.frame.final && cz.frame.version === cz.scene.version"
                                 " && cz.warpVersion === cz.scene.version")
                ms = [g["ms"] for g in got]
                med = lambda key: round(statistics.median(g["timing"].get(key, 0.0) for g in got), 2)
                server = [sum(g["timing"].get(k, 0.0) for k in ("resolve_ms", "embree_ms", "fit_ms", "trace_ms",
                                                                 "encode_ms")) for g in got]
                row = {"scene": name, "edits": edits, "median_ms": round(statistics.median(ms), 1),
                       "p95_ms": round(p95(ms), 1), "first_frame": "%dx%d" % (got[0]["width"], got[0]["height"]),
                       "server_median_ms": round(statistics.median(server), 2),
                       "server_p95_ms": round(p95(server), 2),
                       "post_median_ms": round(statistics.median(g["post"] for g in got), 2),
                       "validate_median_ms": round(statistics.median(g["validate"] for g in got), 2),
                       "received_median_ms": round(statistics.median(g["received"] for g in got), 2),
                       "resolve_ms": med("resolve_ms"), "embree_ms": med("embree_ms"), "fit_ms": med("fit_ms"),
                       "trace_ms": med("trace_ms"), "encode_ms": med("encode_ms"),
                       "embree_kept": sum(1 for g in got if g["timing"].get("embree_kept")),
                       "load": load()}
                rows.append(row)
                print(row, flush=True)
            finally:
                stop_editor(ed)
    finally:
        driver.quit()
    return rows


class Api:
    def __init__(self, url):
        self.base, self.token = url.split("/?token=")

    def call(self, path, body=None):
        req = urllib.request.Request(self.base + path, data=None if body is None else json.dumps(body).encode(),
                                     headers={"X-Cezanne-Token": self.token, "Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.headers, r.read()

    def edit(self, set_):
        return json.loads(self.call("/api/edit", {"set": set_})[1])["version"]

    def final(self, version):
        while True:
            h, _ = self.call("/api/frame?final=1&wait=10000&version=%d" % version)
            if int(h["X-Cezanne-Version"]) >= version and h["X-Cezanne-Final"] == "1":
                return float(h["X-Cezanne-Render-Ms"]), h["X-Cezanne-Reshaded"] == "1", json.loads(h["X-Cezanne-Timing"])


def reuse():
    rows = []
    for name in scenes:
        scene = os.path.join(root, "scenes", name)
        kept, kurl = start_editor(scene, "--no-previews")
        fresh, furl = start_editor(scene, "--no-previews", "--no-reuse")
        try:
            a, b = Api(kurl), Api(furl)
            a.final(1), b.final(1)
            doc = json.loads(a.call("/api/scene")[1])
            mats = len(doc["document"].get("material", []))
            last = len(doc["document"]["object"]) - 1
            t0 = doc["document"]["object"][last].get("translate", [0, 0, 0])
            n0 = doc["projections"][0]["n"]
            kinds = {k: v for k, v in {
                "material": (lambda k: {"material.0.color": [0.3 + 0.1 * (k % 2), 0.5, 0.4]}) if mats else None,
                "geometry": lambda k: {"object.%d.translate" % last: [t0[0] + 0.05 * ((k % 2) + 1), t0[1], t0[2]]},
                "projection": lambda k: {"projection.0.n": [n0[0], round(n0[1] + 0.05 * ((k % 2) * 2 - 1), 6)] + n0[2:]},
            }.items() if k in os.environ.get("CZ_REUSE_KINDS", "material,geometry,projection").split(",")}
            row = {"scene": name, "load": load()}
            for kind, make in kinds.items():
                if make is None:
                    continue
                ta, tb, how = [], [], []
                parts = {"a": {"embree_ms": [], "trace_ms": []}, "b": {"embree_ms": [], "trace_ms": []}}
                for k in range(reuse_edits):
                    s = make(k)
                    for api, out in ((a, ta), (b, tb)) if k % 2 == 0 else ((b, tb), (a, ta)):
                        ms, reshaded, timing = api.final(api.edit(s))
                        out.append(ms)
                        for part, xs in parts["a" if api is a else "b"].items():
                            xs.append(timing[part])
                        if api is a:
                            how.append("reshaded" if reshaded else
                                       ("embree kept" if timing["embree_kept"] else "embree built") +
                                       ", fits kept %d made %d" % (timing["fits_kept"], timing["fits_made"]))
                ra, rb = statistics.median(ta), statistics.median(tb)
                row[kind + "_reuse_ms"] = round(ra, 2)
                row[kind + "_full_ms"] = round(rb, 2)
                row[kind + "_speedup"] = round(rb / ra, 2) if ra > 0 else ""
                row[kind + "_how"] = how[-1]
                for side, name in (("a", "reuse"), ("b", "full")):
                    for part, xs in parts[side].items():
                        row["%s_%s_%s" % (kind, name, part)] = round(statistics.median(xs), 2)
            rows.append(row)
            print(row, flush=True)
        finally:
            stop_editor(kept)
            stop_editor(fresh)
    return rows


def write(rows, file):
    out = os.path.join("/tmp" if os.environ.get("CZ_SCENES") else os.path.join(root, "results", "editor"), file)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    fields = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    print("wrote", out)


if __name__ == "__main__":
    what = os.environ.get("CZ_MEASURE", "latency,reuse").split(",")
    print("load average", load(), flush=True)
    if "latency" in what:
        write(latency(), "latency.csv")
    if "reuse" in what:
        write(reuse(), "reuse.csv")
    print("load average", load(), flush=True)
