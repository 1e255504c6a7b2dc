#!/usr/bin/python3
"""The editor in a real browser (headless Chromium through Selenium): the page
loads, dragging an n(z) control point changes the preview, Save writes the new
n, the transform window draws the warped scene, a second tab closed mid-stream
leaves the server working, and the console stays clean.
Screenshots of each window go to $CZ_EDITOR_SHOTS (the suite gives its build
folder; `CZ_EDITOR_SHOTS=results/editor` regenerates the committed ones). Exits 77 (ctest SKIP) when
Chromium or its driver is not installed.

usage: editor_browser_test.py CEZANNE_BINARY SOURCE_DIR
"""
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib

SKIP = 77


def main():
    binary, source = sys.argv[1], sys.argv[2]
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_bin = shutil.which("chromedriver")
    if not chromium or not driver_bin:
        print("chromium or chromedriver not installed: skipped")
        return SKIP
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
        from selenium.webdriver.common.action_chains import ActionChains
        from selenium.webdriver.common.by import By
    except ImportError:
        print("python3-selenium not installed: skipped")
        return SKIP

    shots = os.environ.get("CZ_EDITOR_SHOTS") or os.path.join(source, "results", "editor")
    os.makedirs(shots, exist_ok=True)
    work = tempfile.mkdtemp(prefix="cz_browser_")
    scene = os.path.join(work, "spherical.toml")
    shutil.copy(os.path.join(source, "scenes", "spherical.toml"), scene)
    editor = subprocess.Popen(
        [binary, "edit", scene, "--port", "0", "--threads", "2", "--width", "320", "--height", "240"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    driver = None
    try:
        line = editor.stdout.readline().strip()
        assert line.startswith("cezanne edit: http://127.0.0.1:"), line
        url = line.split(" ", 2)[2]

        opts = webdriver.ChromeOptions()
        opts.binary_location = chromium
        for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                  "--window-size=1400,1100", "--no-proxy-server"):
            opts.add_argument(a)
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        driver = webdriver.Chrome(service=Service(driver_bin), options=opts)
        driver.set_script_timeout(60)

        def wait(cond, what, timeout=60.0):
            end = time.time() + timeout
            while time.time() < end:
                v = driver.execute_script("return " + cond)
                if v:
                    return v
                time.sleep(0.05)
            raise AssertionError("timed out waiting for " + what)

        # The preview's pixels, as the page drew them.
        digest_js = """
            const c = document.querySelector('[data-test=preview]');
            return Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data).join(',');"""

        driver.get(url)
        wait("window.cz && cz.scene && cz.frame && cz.frame.final", "the first final frame")
        before = hashlib.sha256(driver.execute_script(digest_js).encode()).hexdigest()
        v0 = driver.execute_script("return cz.frame.version")
        n0 = driver.execute_script("return cz.ctrl.n.slice()")
        proj = driver.execute_script("return cz.proj")

        # Drag n_1 upward by 40 pixels.
        curve = driver.find_element(By.CSS_SELECTOR, "[data-test=n-curve]")
        handles = driver.execute_script("return cz.handles('n')")
        w, h = curve.size["width"], curve.size["height"]
        hx, hy = handles[1]["x"], handles[1]["y"]
        (ActionChains(driver).move_to_element_with_offset(curve, int(hx - w / 2), int(hy - h / 2))
         .click_and_hold().move_by_offset(0, -20).move_by_offset(0, -20).release().perform())
        wait("!cz.drag && !cz.inFlight && !cz.queued", "the drag's edits")
        n1 = driver.execute_script("return cz.ctrl.n.slice()")
        assert n1[1] > n0[1] + 0.05, (n0, n1)
        assert n1[0] == n0[0] and n1[2] == n0[2] and n1[3] == n0[3], (n0, n1)
        wait("cz.frame.version > %d && cz.frame.final && cz.scene.version === cz.frame.version" % v0,
             "the final frame of the drag")
        after = hashlib.sha256(driver.execute_script(digest_js).encode()).hexdigest()
        assert after != before, "the preview did not change"
        lat = driver.execute_script("return cz.latencies")
        assert lat, "no edit-to-frame latency recorded"

        # Save to a new file in the scene's folder: it carries the new n.
        name = driver.find_element(By.ID, "saveName")
        name.send_keys("browser-saved.toml")
        driver.find_element(By.CSS_SELECTOR, "[data-test=save]").click()
        saved = wait("cz.saved", "save")
        with open(saved, "rb") as f:
            doc = tomllib.load(f)
        n_saved = doc["projection"][proj]["n"]
        assert abs(n_saved[1] - n1[1]) < 1e-9 and n_saved[1] != n0[1], (n_saved, n0, n1)

        # The transform window: the warped scene, drawn and not empty.
        transform = driver.find_element(By.CSS_SELECTOR, "[data-test=transform]")
        driver.execute_script("arguments[0].scrollIntoView()", transform)
        wait("cz.warpTriangles > 0 && cz.warpVersion === cz.scene.version", "the transform window")
        (ActionChains(driver).move_to_element(transform).click_and_hold().move_by_offset(30, 10)
         .release().perform())
        inked = driver.execute_script("""
            const c = document.querySelector('[data-test=transform]');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0;
            for (let i = 0; i < d.length; i += 4) if (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200) ++n;
            return n;""")
        assert inked > 2000, "transform window nearly empty: %d dark pixels" % inked

        # Undo brings n back: the drag was one undo step.
        driver.find_element(By.CSS_SELECTOR, "[data-test=undo]").click()
        wait("Math.abs(cz.ctrl.n[1] - (%r)) < 1e-9" % n0[1], "undo")
        wait("cz.frame.final && cz.frame.version === cz.scene.version", "the undone frame")

        # A second tab closed mid-stream (its edits going out, its frame poll open):
        # the server carries on and the first tab's next edit gets its frame.
        first = driver.current_window_handle
        driver.switch_to.new_window("tab")
        driver.get(url)
        wait("window.cz && cz.scene && cz.frame", "the second tab's first frame")
        v_before = driver.execute_script("return cz.scene.version")
        driver.execute_script("""
            const n = cz.scene.projections[cz.proj].n.slice();
            for (let k = 0; k < 20; ++k) { n[2] += 0.01; cz.edit({[`projection.${cz.proj}.n`]: n.slice()}); }""")
        time.sleep(0.05)
        driver.close()
        driver.switch_to.window(first)
        driver.execute_script("cz.edit({[`projection.${cz.proj}.n`]: arguments[0]})", n0)
        wait("cz.frame.final && cz.scene.version > %d && cz.frame.version === cz.scene.version" % v_before,
             "the first tab's frame after the second tab closed")
        assert driver.execute_script("return cz.ctrl.n.slice()") == n0

        # Objects panel lists every object.
        rows = driver.find_elements(By.CSS_SELECTOR, "[data-test=objects] tr")
        assert len(rows) == 1 + len(doc.get("object", [])), len(rows)

        for sel, file in (("#functionWindow", "function.png"), ("#volumeWindow", "view-volume.png"),
                          ("#visWindow", "visualization.png"), ("#transformWindow", "transform.png"),
                          ("#objectsWindow", "objects.png")):
            el = driver.find_element(By.CSS_SELECTOR, sel)
            driver.execute_script("arguments[0].scrollIntoView()", el)
            el.screenshot(os.path.join(shots, file))
        driver.execute_script("window.scrollTo(0, 0)")
        driver.save_screenshot(os.path.join(shots, "editor.png"))

        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert not errors, errors
        print("browser test: ok; drag n_1 %.3f -> %.3f; latencies ms %s" %
              (n0[1], n1[1], [round(x["ms"], 1) for x in lat]))
        return 0
    finally:
        if driver:
            driver.quit()
        editor.send_signal(signal.SIGTERM)
        try:
            rc = editor.wait(timeout=20)
        except subprocess.TimeoutExpired:
            editor.kill()
            rc = "killed"
        if rc != 0:
            print("editor exited with", rc, editor.stderr.read())
            sys.exit(1)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
