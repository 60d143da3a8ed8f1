"""A headless screenshot of the web viewer with Debian's chromium (the
browser test of docs/view.md). Chromium is driven over its DevTools pipe
(`--remote-debugging-pipe`: JSON messages, NUL-terminated, on fds 3 and 4),
so no extra package is needed; screenshots are taken until the viewer has
drawn (the page is no longer one colour with a logo: the loading screen) or
the time runs out."""
from __future__ import annotations

import base64
import io
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run")
DRAWN_MAX_SHARE = 0.9   # drawn: no single colour covers more than this share of the pixels


class BrowserError(Exception):
    """The browser could not take or render the page (why, in one line)."""


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def dominant_share(png: bytes) -> float:
    """The share of the pixels of the most common colour (1.0: blank)."""
    from PIL import Image

    im = Image.open(io.BytesIO(png)).convert("RGB")
    colours = im.getcolors(maxcolors=im.width * im.height)
    return max(c for c, _ in colours) / (im.width * im.height)


class _Pipe:
    def __init__(self, proc, to_fd: int, from_fd: int):
        self.proc, self.w, self.r = proc, to_fd, from_fd
        self.n = 0
        self.buf = b""

    def call(self, method: str, params: dict | None = None, session: str | None = None, timeout_s: float = 30):
        import select

        self.n += 1
        msg = {"id": self.n, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        while True:
            while b"\0" in self.buf:
                raw, self.buf = self.buf.split(b"\0", 1)
                m = json.loads(raw)
                if m.get("id") == self.n:
                    if "error" in m:
                        raise BrowserError(f"chromium: {method}: {m['error'].get('message')}")
                    return m.get("result", {})
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise BrowserError(f"chromium did not answer {method}" +
                                   (f" (it exited {self.proc.returncode})" if self.proc.poll() is not None else ""))
            if select.select([self.r], [], [], min(left, 1.0))[0]:
                chunk = os.read(self.r, 1 << 20)
                if not chunk:
                    raise BrowserError("chromium closed its DevTools pipe")
                self.buf += chunk


def screenshot(url: str, out: str | Path, timeout_s: float = 90, size=(1400, 900), settle_s: float = 15,
               ready=None) -> float:
    """Load `url` in headless chromium and write a PNG of it to `out` once
    drawn and at least `settle_s` after the load (the data streams in
    after the first frame), or as soon as `ready(png_bytes)` holds when
    given (then up to `timeout_s` for it); returns the share of its most common colour. BrowserError when
    there is no chromium or the page is still blank after `timeout_s`."""
    exe = chromium()
    if exe is None:
        raise BrowserError("chromium is not installed (apt-get install chromium; tools/setup.sh does)")
    to_r, to_w = os.pipe()
    from_r, from_w = os.pipe()
    with tempfile.TemporaryDirectory(prefix="rtod-chromium-", ignore_cleanup_errors=True) as ud:
        # the child reads commands on fd 3 and writes on fd 4
        def fds():   # via copies: the pipes' own fds may be 3 or 4 themselves
            a, b = os.dup(to_r), os.dup(from_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={ud}", f"--window-size={size[0]},{size[1]}",
                                 "--remote-debugging-pipe", "about:blank"], preexec_fn=fds, close_fds=False,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_r)
        os.close(from_w)
        pipe = _Pipe(proc, to_w, from_r)
        try:
            target = pipe.call("Target.createTarget", {"url": url})["targetId"]
            session = pipe.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            pipe.call("Emulation.setDeviceMetricsOverride", {"width": size[0], "height": size[1],
                                                             "deviceScaleFactor": 1, "mobile": False}, session)
            deadline = time.monotonic() + timeout_s
            settle = time.monotonic() + settle_s
            share = 1.0
            while True:
                time.sleep(2.0)
                png = base64.b64decode(pipe.call("Page.captureScreenshot", {"format": "png"}, session)["data"])
                share = dominant_share(png)
                drawn = share <= DRAWN_MAX_SHARE
                done = (ready(png) if ready is not None else time.monotonic() > settle) if drawn else False
                if done or time.monotonic() > deadline:
                    Path(out).write_bytes(png)
                    break
            if share > DRAWN_MAX_SHARE:
                raise BrowserError(f"chromium did not render the web viewer within {timeout_s:g} s (the page "
                                   f"stays {share:.0%} one colour: its loading screen; without a GPU the viewer "
                                   f"needs WebGL on SwiftShader)")
            return share
        finally:
            try:
                pipe.call("Browser.close", timeout_s=5)
            except BrowserError:
                pass
            if proc.poll() is None:
                proc.terminate()
            proc.wait(timeout=10)
            os.close(to_w)
            os.close(from_r)
