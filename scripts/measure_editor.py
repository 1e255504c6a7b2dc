#!/usr/bin/python3
"""Measures the editor in headless Chromium (not a test: timings are noisy on a
shared machine). For every scene in scenes/: edit-to-first-frame latency at
320x240 on 2 threads, the whole path (the page's fetch, validation, render,
PNG encode, transfer, decode), median and p95 over N edits of n(z); and the
reuse speed-up of a material edit (reshaded from the cached shading inputs)
against a full render of the same final frame.

usage: scripts/measure_editor.py [BUILD_DIR] [EDITS]   -> results/editor/latency.csv
"""
import csv
import os
import statistics
import subprocess
import sys
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
build = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "build")
edits = int(sys.argv[2]) if len(sys.argv) > 2 else 20
binary = os.path.join(build, "cezanne")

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
        time.sleep(0.005)
    raise RuntimeError("timed out: " + cond)


def p95(xs):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]


rows = []
driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
try:
    for name in sorted(os.listdir(os.path.join(root, "scenes"))):
        if not name.endswith(".toml"):
            continue
        scene = os.path.join(root, "scenes", name)
        ed = subprocess.Popen([binary, "edit", scene, "--port", "0", "--threads", "2", "--width", "320",
                               "--height", "240"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            url = ed.stdout.readline().strip().split(" ", 2)[2]
            driver.get(url)
            wait(driver, "window.cz && cz.scene && cz.frame && cz.frame.final")
            lat = []
            for k in range(edits):
                n = driver.execute_script("return cz.scene.projections[0].n.slice()")
                n[1] = round(n[1] + (0.05 if k % 2 == 0 else -0.05), 6)
                driver.execute_script("cz.latencies = []; cz.edit({'projection.0.n': arguments[0]})", n)
                lat.append(wait(driver, "cz.latencies.length && cz.latencies[0].ms"))
                # Let it refine to the final frame before the next edit (an idle user).
                wait(driver, "!cz.inFlight && cz.frame.final && cz.frame.version === cz.scene.version")
            full = driver.execute_script("return cz.frame.renderMs")
            reshade = ""
            if driver.execute_script("return (cz.scene.document.material || []).length > 0"):
                times = []
                for k in range(5):
                    c = [0.3 + 0.1 * (k % 2), 0.5, 0.4]
                    driver.execute_script("cz.edit({'material.0.color': arguments[0]})", c)
                    wait(driver, "!cz.inFlight && cz.frame.final && cz.frame.version === cz.scene.version")
                    if driver.execute_script("return cz.frame.reshaded"):
                        times.append(driver.execute_script("return cz.frame.renderMs"))
                reshade = min(times) if times else ""
            row = {"scene": name, "edits": edits, "median_ms": round(statistics.median(lat), 1),
                   "p95_ms": round(p95(lat), 1), "full_render_ms": round(full, 1),
                   "reshade_ms": round(reshade, 1) if reshade != "" else "",
                   "reshade_speedup": round(full / reshade, 1) if reshade else ""}
            rows.append(row)
            print(row, flush=True)
        finally:
            ed.terminate()
            ed.wait(timeout=20)
finally:
    driver.quit()

out = os.path.join(root, "results", "editor", "latency.csv")
os.makedirs(os.path.dirname(out), exist_ok=True)
with open(out, "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
    w.writeheader()
    w.writerows(rows)
print("wrote", out)
