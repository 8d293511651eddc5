"""The viewer page in a real browser: headless Chromium driven by Selenium loads the page, waits for
the image, drags the isovalue slider (the image changes and is byte-identical to /api/image.png of
the new scene), orbits by a mouse drag (the camera of /api/scene moves), and takes a screenshot.

    ISOSPLINE_EXE=build/isospline /usr/bin/python3 tests/view/view_browser_test.py

Exits 77 (ctest: skipped) when chromium, chromedriver or python3-selenium is missing. The screenshot
goes to viewer.png in the working folder; with ISOSPLINE_UPDATE_SCREENSHOT=1 also to
docs/images/viewer.png, the one README.md shows (a test run does not rewrite tracked files).
"""

import base64
import importlib.util
import json
import os
import shutil
import signal
import sys
import time

CHROMEDRIVER = "/usr/bin/chromedriver"
SOURCE_DIR = os.environ.get("ISOSPLINE_SOURCE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))


def browser_missing():
    if not (shutil.which("chromium") or shutil.which("chromium-browser")):
        return "chromium is not installed"
    if not os.path.exists(CHROMEDRIVER):
        return "chromedriver is not installed (chromium-driver)"
    if importlib.util.find_spec("selenium") is None:
        return "selenium is not installed (python3-selenium)"
    return None


def wait_for(driver, script, timeout=60, what="the page"):
    end = time.time() + timeout
    while time.time() < end:
        if driver.execute_script(script):
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}: {script}")


def shown_png(driver):
    data = driver.execute_async_script("window.isospline.shownPng().then(arguments[arguments.length - 1])")
    assert data, "no frame shown"
    return base64.b64decode(data)


def settle(driver, what):
    # Idle: nothing queued or in flight, and the last frame is the finest level for this scene.
    wait_for(driver, "return window.isospline && window.isospline.idle() && window.isospline.state.frames > 0",
             what=what)


def test_viewer_page_in_chromium():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    from view_util import Viewer, as_json, png_size

    viewer = Viewer()
    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1040,760", "--hide-scrollbars", "--force-device-scale-factor=1"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        # A scene worth looking at, set through the API: a translucent outer surface, a clip plane.
        status, _, body = viewer.post("/api/scene", json.dumps({
            "image": {"width": 600, "height": 600},
            "surfaces": [{"iso": 0.5}, {"iso": 0.3, "color": [0.9, 0.45, 0.25], "opacity": 0.35}],
            "clip": {"planes": [[0, 1, 0, 0.25]]}}))
        assert status == 200, body
        driver.set_script_timeout(30)
        driver.get(viewer.url + "?maxspp=4")
        settle(driver, "the first image")
        first = shown_png(driver)
        assert png_size(first) == (600, 600)

        # Drag the first surface's isovalue slider to the left.
        slider = driver.find_element(By.CSS_SELECTOR, ".surface .iso")
        ActionChains(driver).click_and_hold(slider).pause(0.1).move_by_offset(-10, 0).pause(0.1) \
            .move_by_offset(-10, 0).pause(0.1).release().perform()
        iso = driver.execute_script("return window.isospline.state.model.surfaces[0].iso")
        assert iso < 0.5, iso
        settle(driver, "the image after the isovalue drag")
        after = shown_png(driver)
        assert after != first
        scene = as_json(viewer.get("/api/scene")[2])
        assert scene["surfaces"][0]["iso"] == iso
        shown = driver.execute_script("return window.isospline.state.shown")
        status, _, expected = viewer.get(f"/api/image.png?width={shown['width']}&height={shown['height']}"
                                         f"&spp={shown['spp']}")
        assert status == 200 and after == expected  # what the page shows is the API's image

        # Orbit: drag on the image moves the auto camera.
        camera = scene["camera"]
        view = driver.find_element(By.ID, "view")
        ActionChains(driver).move_to_element(view).click_and_hold().pause(0.1).move_by_offset(40, 10) \
            .pause(0.1).move_by_offset(40, 10).pause(0.1).release().perform()
        settle(driver, "the image after the orbit")
        moved = as_json(viewer.get("/api/scene")[2])["camera"]
        assert moved["azimuth"] != camera["azimuth"] and moved["elevation"] != camera["elevation"], moved
        assert shown_png(driver) != after
        assert driver.execute_script("return window.isospline.state.errors") == 0
        assert driver.find_element(By.ID, "stat-cells").text not in ("", "-")

        shot = driver.get_screenshot_as_png()
        with open("viewer.png", "wb") as f:
            f.write(shot)
        if os.environ.get("ISOSPLINE_UPDATE_SCREENSHOT") == "1":
            with open(os.path.join(SOURCE_DIR, "docs/images/viewer.png"), "wb") as f:
                f.write(shot)
    finally:
        driver.quit()
        assert viewer.stop(signal.SIGINT) == 0


if __name__ == "__main__":
    missing = browser_missing()
    if missing:
        print(f"view_browser: skipped: {missing}")
        sys.exit(77)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import pytest

    sys.exit(pytest.main([os.path.abspath(__file__), "-q", "-p", "no:cacheprovider"]))
