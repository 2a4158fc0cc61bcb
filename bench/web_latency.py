"""Scan to browser: how long after the engine publishes a scan its values are on the page.

``plc-runtime run`` (split: engine and comm processes, real clock, default project) serves
the web HMI on a free port; Debian's headless Chromium (Selenium, /usr/bin/chromium) opens
the Overview page. For every live message the page records, once it has put the values
into the page, ``Date.now() - wall`` where ``wall`` is the UNIX time the engine stamped
on the snapshot at publication: the scan-to-browser latency, including the web server's
20 Hz poll of the snapshot, the WebSocket and the page's own update. The browser and the
runtime share this machine's clock. Also reported: the page's update rate.

    python -m bench.web_latency [--seconds 20]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .common import emit, machine, pct

FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
)


def start_runtime(data: Path) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", "hmi_tags.yaml",
         "--data-dir", str(data), "--modbus-port", "0", "--opcua-port", "0",
         "--web-port", "0"],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, start_new_session=True)
    assert proc.stderr is not None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        m = re.search(r"web HMI on (http://\S+/)", line)
        if m:
            return proc, m.group(1)
    proc.kill()
    raise RuntimeError("the runtime did not start its web HMI")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args(argv)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start_runtime(Path(tmp) / "data")
        options = webdriver.ChromeOptions()
        options.binary_location = "/usr/bin/chromium"
        for flag in FLAGS:
            options.add_argument(flag)
        profile = Path(tmp) / "profile"
        options.add_argument(f"--user-data-dir={profile}")
        driver = webdriver.Chrome(options=options,
                                  service=Service(executable_path="/usr/bin/chromedriver"))
        try:
            driver.get(url + "overview")
            t0 = time.monotonic()
            while driver.execute_script("return HMI.messages") < 20:
                if time.monotonic() - t0 > 30:
                    raise RuntimeError("the page gets no live values")
                time.sleep(0.1)
            driver.execute_script("HMI.lag.length = 0; HMI.t0 = Date.now(); HMI.m0 = HMI.messages")
            time.sleep(args.seconds)
            lag, rate = driver.execute_script(
                "return [HMI.lag.slice(), 1000 * (HMI.messages - HMI.m0) / (Date.now() - HMI.t0)]")
        finally:
            driver.quit()
            proc.terminate()
            proc.wait(30)
            shutil.rmtree(profile, ignore_errors=True)
    emit("web_scan_to_browser_ms", **pct([x * 1000.0 for x in lag[-1000:]]),
         updates_per_s=round(float(rate), 1), seconds=args.seconds,
         goal="p99 < 200 ms, >= 5 updates/s", **machine())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
