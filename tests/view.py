"""`uvu view` in a real headless Chromium (Debian's chromium + chromium-driver, selenium).

    python tests/view.py UVU_BINARY            # the test (tests/look.rs runs it)
    python tests/view.py UVU_BINARY --bench    # frame rate at 170 joints, first picture at 10k clips

The test: the page of a dataset built from samples/ (with its raw folder and the shipped
NEC tokenizer), of its augmentation, and of single FBX and GLB samples; no console errors;
the list lists every clip; a picked clip is drawn (the canvas is not empty, and the joints'
pixels are where window.uvu.project puts them); play advances the frame counter; hovering a
joint names it; the reconstruction, transfer and raw panels draw a second, third and fourth
skeleton. Skips (exit 0, saying so) where chromium or chromedriver is missing, except
under CI (CI set), where .ci/run installs them and their absence fails.
"""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BACKGROUND = (250, 250, 250)
JOINT = (28, 66, 105)  # the first panel's joint colour (app.js COLOURS[0] x 0.6)


def browser():
    """A headless Chromium driven by chromedriver, or None (after saying why) to skip."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver") or "/usr/bin/chromedriver"
    if not chromium or not Path(driver).exists():
        why = "chromium or chromedriver is missing (apt-get install chromium chromium-driver)"
        if os.environ.get("CI"):
            sys.exit(f"FAILED: {why}; .ci/run installs them")
        print(f"SKIPPED: {why}")
        return None
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--window-size=1400,900",
        "--force-device-scale-factor=1",
        # WebGL without a GPU: Chromium's software renderer.
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--ignore-gpu-blocklist",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(driver), options=options)


class Viewer:
    """`uvu view ARGS` running; its URL."""

    def __init__(self, uvu: str, *args: str | Path):
        started = time.perf_counter()
        self.process = subprocess.Popen(
            [uvu, "view", *map(str, args)], stdout=subprocess.PIPE, text=True
        )
        line = self.process.stdout.readline()
        self.startup_s = time.perf_counter() - started
        self.url = next(w for w in line.split() if w.startswith("http://127.0.0.1:"))

    def stop(self):
        self.process.kill()
        self.process.wait()


def wait(driver, condition: str, timeout: float = 60.0):
    """Waits until the JavaScript expression `condition` is truthy; returns its value."""
    deadline = time.time() + timeout
    while True:
        value = driver.execute_script(f"return {condition};")
        if value:
            return value
        if time.time() > deadline:
            errors = driver.execute_script("return window.uvu && window.uvu.errors;")
            raise AssertionError(
                f"timed out waiting for {condition} (page errors: {errors})"
            )
        time.sleep(0.1)


def canvas_image(driver):
    from PIL import Image

    canvas = driver.find_element("id", "canvas")
    return Image.open(io.BytesIO(canvas.screenshot_as_png)).convert("RGB")


def near(a, b, tolerance=40):
    return all(abs(x - y) <= tolerance for x, y in zip(a, b))


def check_drawn(driver, panel: int, colour=None, share=0.8):
    """The canvas is not empty, and the pixels where panel `panel`'s joints project are
    the joints' (colour, or at least not the background)."""
    image = canvas_image(driver)
    pixels = image.load()
    width, height = image.size
    drawn = sum(
        1
        for x in range(0, width, 4)
        for y in range(0, height, 4)
        if pixels[x, y] != BACKGROUND
    )
    assert drawn > 50, f"the canvas is empty ({drawn} non-background samples)"
    points = driver.execute_script(f"return window.uvu.project({panel});")
    inside = [(x, y) for x, y in points if 0 <= x < width and 0 <= y < height]
    assert len(inside) >= share * len(points), (
        f"panel {panel}: joints off the canvas: {points}"
    )

    def hit(x, y):
        c = pixels[int(x), int(y)]
        return near(c, colour) if colour else c != BACKGROUND

    hits = sum(1 for x, y in inside if hit(x, y))
    assert hits >= share * len(inside), (
        f"panel {panel}: {hits} of {len(inside)} joints drawn"
    )
    return hits


def console_errors(driver):
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def open_page(driver, viewer: Viewer):
    driver.get(viewer.url)
    wait(driver, "window.uvu && window.uvu.draws >= 1")
    return driver.execute_script("return window.uvu.info;")


def run(uvu: str, *args):
    return subprocess.run([uvu, *map(str, args)], check=True, capture_output=True)


def build_samples(uvu: str, tmp: Path) -> Path:
    """The dataset of samples/ (scripts/examples.sh's), in tmp/dataset."""
    data = tmp / "dataset"
    run(
        uvu,
        "build",
        "--source",
        "bvh",
        "--input",
        ROOT / "samples",
        "--pipeline",
        ROOT / "pipelines/samples.toml",
        "--out",
        data,
    )
    return data


def dataset_page(driver, uvu: str, tmp: Path):
    data, augmented = build_samples(uvu, tmp), tmp / "augmented"
    run(uvu, "augment", "--data", data, "--out", augmented, "--mirror")
    model = ROOT / "models/nec-rvq6"
    viewer = Viewer(uvu, data, "--input", ROOT / "samples", "--model", model)
    try:
        info = open_page(driver, viewer)
        rows = driver.execute_script(
            "return document.querySelectorAll('#list .row').length;"
        )
        assert rows == info["clips"], f"the list shows {rows} of {info['clips']} clips"
        first_ms = driver.execute_script("return window.uvu.firstPictureMs;")
        check_drawn(driver, 0, JOINT)
        # Pick the dog.
        dog = driver.execute_script(
            "return window.uvu.rows.find(r => r.subset === 'quadruped').id;"
        )
        driver.find_element("css selector", f'.row[data-id="{dog}"]').click()
        wait(
            driver,
            f"window.uvu.panels.length && window.uvu.panels[0].figure.label === {json.dumps(dog)}",
        )
        check_drawn(driver, 0, JOINT)
        # Play.
        before = driver.find_element("id", "counter").text
        draws = driver.execute_script("return window.uvu.draws;")
        driver.find_element("id", "play").click()
        # The dog clip is 30 frames (1 s) and loops: wait for a counter that differs.
        wait(
            driver,
            f"window.uvu.draws > {draws} + 2 && "
            f"document.getElementById('counter').textContent !== {json.dumps(before)}",
        )
        driver.find_element("id", "play").click()
        # Hover the root: its name.
        hover_root(driver)
        # Beside it: the reconstruction (errors as colour), the transfer of the walk onto
        # the dog's skeleton, the raw file.
        add(driver, "model:nec-rvq6")
        walk = "bvh/cmu_02_01_walk#0"
        driver.find_element("css selector", f'.row[data-id="{walk}"]').click()
        wait(driver, f"window.uvu.panels[0].figure.label === {json.dumps(walk)}")
        driver.find_element("id", "target").send_keys(dog)
        add(driver, "transfer:nec-rvq6")
        add(driver, "raw")
        for panel in range(3):
            check_drawn(driver, panel)
        labels = driver.execute_script(
            "return window.uvu.panels.map(p => p.figure.label);"
        )
        assert labels[1] == f"{walk} on {dog}", labels
        # Rejects are listed.
        if info["rejects"]:
            driver.find_element("id", "tab-rejects").click()
            wait(driver, "document.querySelectorAll('#list .row').length > 0")
        errors = console_errors(driver)
        assert not errors, f"console errors: {errors}"
        print(
            f"dataset page: {info['clips']} clips, first picture {first_ms:.0f} ms after load"
        )
    finally:
        viewer.stop()
    viewer = Viewer(uvu, augmented)
    try:
        open_page(driver, viewer)
        # An augmented clip opens beside its source.
        wait(driver, "window.uvu.panels.length === 2")
        check_drawn(driver, 0, JOINT)
        check_drawn(driver, 1)
        assert not console_errors(driver)
        print("augmented page: the first variant beside its source")
    finally:
        viewer.stop()


def add(driver, show: str):
    from selenium.webdriver.support.ui import Select

    n = driver.execute_script("return window.uvu.panels.length;")
    Select(driver.find_element("id", "show")).select_by_value(show)
    driver.find_element("id", "add").click()
    wait(driver, f"window.uvu.panels.length === {n + 1}", timeout=120)


def hover_root(driver):
    from selenium.webdriver.common.action_chains import ActionChains

    canvas = driver.find_element("id", "canvas")
    x, y = driver.execute_script("return window.uvu.project(0)[0];")
    size = canvas.size
    ActionChains(driver).move_to_element_with_offset(
        canvas, int(x - size["width"] / 2), int(y - size["height"] / 2)
    ).perform()
    name = driver.execute_script("return window.uvu.panels[0].figure.names[0];")
    tip = wait(
        driver,
        "document.getElementById('tip').style.display === 'block' && "
        "document.getElementById('tip').textContent",
    )
    assert tip.startswith(name), f"hovering the root shows {tip!r}, not {name!r}"


def file_pages(driver, uvu: str):
    for name in ("blender_cmu_02_01.fbx", "blender_cmu_02_01.glb"):
        viewer = Viewer(uvu, ROOT / "samples" / name)
        try:
            info = open_page(driver, viewer)
            assert info["kind"] == "file" and info["clips"] >= 1
            check_drawn(driver, 0, JOINT)
            add(driver, "raw")
            check_drawn(driver, 1)
            assert not console_errors(driver)
            print(f"{name}: drawn")
        finally:
            viewer.stop()


def many_joints_bvh(path: Path, joints: int = 170, frames: int = 300) -> int:
    """A BVH of `joints` joints: a root with chains of 8 joints rising from it, every
    joint swinging. Returns the joint count."""
    lines = [
        "HIERARCHY",
        "ROOT root",
        "{",
        "  OFFSET 0 0 0",
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    n, chains = 1, 0
    while n < joints:
        length = min(8, joints - n)
        x, z = 2.0 * (chains % 5 - 2), 2.0 * (chains // 5 % 4 - 1.5)
        for k in range(length):
            pad = "  " * (k + 1)
            offset = f"{x} 1 {z}" if k == 0 else "0 2 0"
            lines += [
                f"{pad}JOINT c{chains}_{k}",
                pad + "{",
                f"{pad}  OFFSET {offset}",
                f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation",
            ]
        pad = "  " * (length + 1)
        lines += [f"{pad}End Site", pad + "{", f"{pad}  OFFSET 0 2 0", pad + "}"]
        lines += ["  " * (k + 1) + "}" for k in reversed(range(length))]
        n, chains = n + length, chains + 1
    lines += ["}", "MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    for t in range(frames):
        row = [0.5 * t, 10.0, 0.0]
        for j in range(n):
            a = 20 * math.sin(0.1 * t + j)
            row += [a, 0.5 * a, 0.0]
        lines.append(" ".join(f"{v:.4f}" for v in row))
    path.write_text("\n".join(lines) + "\n")
    return n


def playing_fps(driver, uvu: str, path: Path) -> float:
    """Frames the page draws per second while playing `path`."""
    viewer = Viewer(uvu, path)
    try:
        open_page(driver, viewer)
        driver.find_element("id", "play").click()
        time.sleep(4.0)
        return driver.execute_script("return window.uvu.fps(3000);")
    finally:
        viewer.stop()


def bench(driver, uvu: str, tmp: Path):
    bvh = tmp / "many.bvh"
    joints = many_joints_bvh(bvh)
    many = playing_fps(driver, uvu, bvh)
    walk = playing_fps(driver, uvu, ROOT / "samples/cmu_02_01_walk.bvh")
    print(
        f"frames drawn per second while playing (SwiftShader, software WebGL): {joints} "
        f"joints {many:.1f}, the 31-joint walk {walk:.1f} ({many / walk:.2f}x)"
    )
    # 10k clips: the development corpus, each clip with rest-pose variants.
    corpus, data, big = ROOT.parent / "shared/data", tmp / "dev", tmp / "big"
    summary = run(
        uvu,
        "build",
        "--source",
        "bvh",
        "--input",
        corpus,
        "--pipeline",
        ROOT / "pipelines/dev.toml",
        "--out",
        data,
        "--json",
    ).stdout
    clips = json.loads(summary)["clips"]
    started = time.perf_counter()
    k = -(-10000 // clips)
    run(uvu, "augment", "--data", data, "--out", big, "--rest-pose", k)
    made_s = time.perf_counter() - started
    viewer = Viewer(uvu, big)
    try:
        started = time.perf_counter()
        info = open_page(driver, viewer)
        wall = time.perf_counter() - started
        first_ms = driver.execute_script("return window.uvu.firstPictureMs;")
        print(
            f"{info['clips']} clips (uvu augment made them in {made_s:.0f} s): "
            f"server ready {viewer.startup_s:.2f} s after start, first picture "
            f"{first_ms:.0f} ms after the page began, {wall:.2f} s from driver.get"
        )
    finally:
        viewer.stop()


def main():
    uvu = sys.argv[1]
    driver = browser()
    if driver is None:
        return
    try:
        with tempfile.TemporaryDirectory() as tmp:
            if "--bench" in sys.argv:
                bench(driver, uvu, Path(tmp))
            else:
                dataset_page(driver, uvu, Path(tmp))
                file_pages(driver, uvu)
    finally:
        driver.quit()


if __name__ == "__main__":
    main()
