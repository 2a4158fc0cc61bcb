"""Scan to browser: how long after the engine publishes a scan its values are on the page.

``plc-runtime run`` (split: engine and comm processes, real clock, default project) serves
the web HMI on a free port; Debian's headless Chromium (Selenium, /usr/bin/chromium) opens
the Overview page. For every live message the page records, once it has put the values
into the page, ``Date.now() - wall`` where ``wall`` is the UNIX time the engine stamped
on the snapshot at publication: the scan-to-browser latency, including the web server's
20 Hz poll of the snapshot, the WebSocket and the page's own update. The browser and the
runtime share this machine's clock. Also reported: the page's update rate.

    python -m bench.web_latency [--seconds 20] [--browsers 5 --page trends]

With ``--browsers N`` it opens N headless browsers on ``--page`` and reports each one's
update rate, and the scan's own wake-up lateness over the same time (the engine's
``task.main.lateness_p99_ms`` / ``lateness_max_ms`` as the API reads them at the end): a
first look at the issue's load goal, not yet the side-by-side comparison of ``bench.load``.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

from .common import emit, machine, pct

FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
)


def start_runtime(data: Path) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.cli", "run",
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


def browser(tmp: Path, n: int) -> Any:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp / f'profile{n}'}")
    return webdriver.Chrome(options=options,
                            service=Service(executable_path="/usr/bin/chromedriver"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--browsers", type=int, default=1)
    ap.add_argument("--page", default="overview")
    args = ap.parse_args(argv)
    drivers: list[Any] = []
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start_runtime(Path(tmp) / "data")
        try:
            for i in range(args.browsers):
                d = browser(Path(tmp), i)
                drivers.append(d)
                d.get(url + args.page)
            t0 = time.monotonic()
            for d in drivers:
                while d.execute_script("return HMI.messages") < 20:
                    if time.monotonic() - t0 > 60:
                        raise RuntimeError("a page gets no live values")
                    time.sleep(0.1)
            for d in drivers:
                d.execute_script(
                    "HMI.lag.length = 0; HMI.t0 = Date.now(); HMI.m0 = HMI.messages")
            time.sleep(args.seconds)
            results = [d.execute_script(
                "return [HMI.lag.slice(), 1000 * (HMI.messages - HMI.m0) / (Date.now() - HMI.t0)]")
                for d in drivers]
            names = "task.main.lateness_p99_ms,task.main.lateness_max_ms,task.main.overruns"
            with urllib.request.urlopen(f"{url}api/tags?names={names}", timeout=10) as r:
                scan = json.load(r)
        finally:
            for d in drivers:
                d.quit()
            proc.terminate()
            proc.wait(30)
            shutil.rmtree(Path(tmp), ignore_errors=True)
    lag = [x * 1000.0 for res in results for x in res[0][-1000:]]
    emit("web_scan_to_browser_ms", **pct(lag), page=args.page, browsers=args.browsers,
         updates_per_s=[round(float(res[1]), 1) for res in results], seconds=args.seconds,
         scan_lateness_p99_ms=scan["task.main.lateness_p99_ms"],
         scan_lateness_max_ms=scan["task.main.lateness_max_ms"],
         overruns=scan["task.main.overruns"],
         goal="p99 < 200 ms, >= 5 updates/s", **machine())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
