"""A thin Selenium driver for the dashboard system test (tests/system/dashboard.rs).

It reads one JSON command per line on stdin and answers one JSON line on
stdout, so the Rust test holds the scenario and every assertion. Commands:
  {"cmd": "open", "url": U, "width": W, "height": H}   new headless Chromium window
  {"cmd": "eval", "js": "return ..."}                   run a script, answer its value
  {"cmd": "wait", "js": "return ...", "timeout_s": T}   poll until the value is truthy
  {"cmd": "click", "css": SELECTOR}                     a real (WebDriver) click
  {"cmd": "type", "css": SELECTOR, "text": T}           type into a field
  {"cmd": "shot", "css": SELECTOR, "path": P, "page_path": P2}
        saves the element's and the page's screenshots (PNG), answers how many
        of the element's pixels differ from its most common colour
  {"cmd": "logs"}                                       console entries since the last call
  {"cmd": "quit"}
Answers: {"ok": VALUE} or {"error": "..."}.
"""

import json
import sys
import time
from collections import Counter

from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys

driver = None


def start(cmd):
    global driver
    if driver is not None:
        driver.quit()
    opts = webdriver.ChromeOptions()
    opts.binary_location = cmd["chromium"]
    for a in [
        "--headless=new",
        "--no-sandbox",  # the test may run as root (CI)
        "--disable-dev-shm-usage",
        "--disable-gpu-sandbox",
        "--use-angle=swiftshader",  # WebGL in software: no GPU here
        "--enable-unsafe-swiftshader",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--window-size={cmd['width']},{cmd['height']}",
        f"--user-data-dir={cmd['profile']}",
    ]:
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=cmd["chromedriver"]), options=opts)
    driver.set_page_load_timeout(60)
    driver.set_script_timeout(30)
    # The window's outer size includes no browser chrome in headless mode, but
    # set the viewport explicitly to be sure.
    driver.execute_cdp_cmd(
        "Emulation.setDeviceMetricsOverride",
        {"width": cmd["width"], "height": cmd["height"], "deviceScaleFactor": 1, "mobile": cmd["width"] < 600},
    )
    driver.get(cmd["url"])
    return driver.execute_script("return [window.innerWidth, window.innerHeight]")


def wait(cmd):
    deadline = time.monotonic() + cmd.get("timeout_s", 30)
    last = None
    while True:
        try:
            last = driver.execute_script(cmd["js"])
            if last:
                return last
        except Exception as e:  # the page may be between states
            last = f"script error: {e}"
        if time.monotonic() > deadline:
            raise TimeoutError(f"not true within {cmd.get('timeout_s', 30)} s: {cmd['js']} (last: {last!r})")
        time.sleep(0.1)


def shot(cmd):
    el = driver.find_element(By.CSS_SELECTOR, cmd["css"])
    el.screenshot(cmd["path"])
    if cmd.get("page_path"):
        driver.save_screenshot(cmd["page_path"])
    img = Image.open(cmd["path"]).convert("RGB")
    px = list(img.getdata())
    background, _ = Counter(px).most_common(1)[0]
    differ = sum(1 for p in px if max(abs(a - b) for a, b in zip(p, background)) > 24)
    return {"width": img.width, "height": img.height, "background": background, "differ": differ}


def handle(cmd):
    c = cmd["cmd"]
    if c == "open":
        return start(cmd)
    if c == "eval":
        return driver.execute_script(cmd["js"])
    if c == "wait":
        return wait(cmd)
    if c == "click":
        driver.find_element(By.CSS_SELECTOR, cmd["css"]).click()
        return True
    if c == "type":
        el = driver.find_element(By.CSS_SELECTOR, cmd["css"])
        # Select and delete by keys (WebDriver's clear() fires no `input` event).
        el.send_keys(Keys.CONTROL, "a")
        el.send_keys(Keys.BACKSPACE)
        if cmd["text"]:
            el.send_keys(cmd["text"])
        return True
    if c == "shot":
        return shot(cmd)
    if c == "logs":
        return [{"level": e["level"], "message": e["message"]} for e in driver.get_log("browser")]
    raise ValueError(f"unknown command {c}")


def main():
    for line in sys.stdin:
        cmd = json.loads(line)
        if cmd["cmd"] == "quit":
            break
        try:
            out = {"ok": handle(cmd)}
        except Exception as e:
            out = {"error": f"{type(e).__name__}: {e}"}
        print(json.dumps(out), flush=True)
    if driver is not None:
        driver.quit()


if __name__ == "__main__":
    try:
        main()
    finally:
        if driver is not None:
            try:
                driver.quit()
            except Exception:
                pass
