#!/usr/bin/env python3
"""Checks a shes 3D replay page in headless Chromium (standard library only).

    python3 tools/check_replay.py --shes target/release/shes \
        --checkpoint docs/runs/gather-shes-glorot/checkpoints/latest.ckpt \
        [--chromium chromium] [--shots DIR]

Writes the replay with `shes render ... --out ep.html`, opens it through
the DevTools protocol (over --remote-debugging-pipe, so no port and no
websocket library), plays it to the end, and fails unless:
  - the file holds no http:// or https:// reference;
  - the page logs no console error and throws no exception;
  - the page's frame count is the episode's steps + 1 (one at reset) and
    playing ends on the last one;
  - the screenshot after playing is not blank: most pixels differ from the
    background, the luminance varies, and the robot's colour is there.
Screenshots go to --shots (frame 0, the end, and the orbit camera).
"""

import argparse
import base64
import fcntl
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import time
import zlib


class DevTools:
    """A browser driven over its DevTools pipe (fd 3 in, fd 4 out)."""

    def __init__(self, chromium, profile, size):
        to_child_r, self.to_child = os.pipe()
        self.from_child, from_child_w = os.pipe()

        def pipes_on_3_and_4():
            high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_child_r, from_child_w)]
            os.dup2(high[0], 3)
            os.dup2(high[1], 4)

        args = [
            chromium,
            "--headless=new",
            "--remote-debugging-pipe",
            "--no-sandbox",
            "--no-first-run",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--hide-scrollbars",
            f"--window-size={size[0]},{size[1]}",
            f"--user-data-dir={profile}",
            "about:blank",
        ]
        self.proc = subprocess.Popen(
            args,
            preexec_fn=pipes_on_3_and_4,
            close_fds=False,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self.next_id = 0
        self.buffer = b""
        self.events = []

    def _read_message(self, deadline):
        while b"\0" not in self.buffer:
            if time.monotonic() > deadline:
                raise TimeoutError("no answer from chromium")
            chunk = os.read(self.from_child, 1 << 16)
            if not chunk:
                raise RuntimeError("chromium closed its DevTools pipe")
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method, params=None, session=None, timeout=60):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self.to_child, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]
            self.events.append(reply)

    def close(self):
        try:
            self.call("Browser.close", timeout=10)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def png_pixels(png):
    """(width, height, rows of RGB tuples) of an 8-bit RGB or RGBA PNG."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat = 8, b""
    while pos < len(png):
        length, kind = struct.unpack(">I4s", png[pos : pos + 8])
        body = png[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and color in (2, 6) and interlace == 0, "unexpected PNG layout"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    channels = 3 if color == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, previous = [], bytearray(stride)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = previous[i]
            c = previous[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append([tuple(line[x * channels : x * channels + 3]) for x in range(width)])
        previous = line
    return width, height, rows


def pixel_statistics(png, background):
    """Share of pixels off the background, luminance std, share robot-coloured."""
    _, _, rows = png_pixels(png)
    pixels = [p for row in rows[::2] for p in row[::2]]
    off = sum(1 for p in pixels if max(abs(p[k] - background[k]) for k in range(3)) > 12)
    luma = [0.299 * r + 0.587 * g + 0.114 * b for r, g, b in pixels]
    mean = sum(luma) / len(luma)
    std = (sum((x - mean) ** 2 for x in luma) / len(luma)) ** 0.5
    # The robot's tan, lit or in shade: red well above blue, green between.
    tan = sum(1 for r, g, b in pixels if r > 70 and r - b > 0.35 * r and b < g < r)
    n = len(pixels)
    return {"off_background": off / n, "luminance_std": std, "robot_share": tan / n}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shes", default="target/release/shes")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--chromium", default="chromium")
    ap.add_argument("--shots", help="folder for the screenshots")
    ap.add_argument("--speed", type=float, default=8.0, help="playback speed while checking")
    args = ap.parse_args()

    failures = []
    work = tempfile.mkdtemp(prefix="shes-replay-")
    page = os.path.join(work, "ep.html")
    render = subprocess.run(
        [args.shes, "render", "--checkpoint", args.checkpoint, "--out", page],
        capture_output=True,
        text=True,
    )
    if render.returncode != 0:
        sys.exit(f"shes render failed: {render.stderr}")
    print(render.stderr.strip())
    steps = int(re.search(r"(\d+) steps?", render.stderr).group(1))
    html = open(page, encoding="utf-8").read()
    if "http://" in html or "https://" in html:
        failures.append("the page holds an http(s) reference")

    browser = DevTools(args.chromium, os.path.join(work, "profile"), (1280, 720))
    try:
        target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Page"):
            browser.call(f"{domain}.enable", session=session)
        browser.call("Page.navigate", {"url": "file://" + page}, session=session)

        def evaluate(expression):
            result = browser.call(
                "Runtime.evaluate",
                {"expression": expression, "returnByValue": True, "awaitPromise": True},
                session=session,
            )
            if "exceptionDetails" in result:
                raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
            return result["result"].get("value")

        def wait_for(expression, seconds):
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                if evaluate(f"!!(window.replay && ({expression}))"):
                    return True
                time.sleep(0.1)
            return False

        def screenshot(name):
            png = base64.b64decode(browser.call("Page.captureScreenshot", {"format": "png"}, session=session)["data"])
            if args.shots:
                os.makedirs(args.shots, exist_ok=True)
                with open(os.path.join(args.shots, name), "wb") as f:
                    f.write(png)
            return png

        if not wait_for("replay.drawn > 0", 30):
            failures.append("the page drew no frame in 30 s")
        else:
            frames = evaluate("replay.frames")
            print(f"page: {frames} frames, {evaluate('replay.steps')} steps")
            if frames != steps + 1:
                failures.append(f"{frames} frames for an episode of {steps} steps (want steps + 1)")
            screenshot("replay-start.png")
            started = time.monotonic()
            evaluate(f"replay.play({args.speed}), true")
            played = wait_for("!replay.playing && replay.frame === replay.frames - 1", 120)
            seconds = time.monotonic() - started
            if not played:
                failures.append("playing did not reach the last frame in 120 s")
            drawn, visited = evaluate("replay.drawn"), evaluate("replay.visited")
            print(f"played {frames} frames at {args.speed}x in {seconds:.1f} s: {drawn} drawn, {visited} distinct")
            time.sleep(0.3)
            end = screenshot("replay-end.png")
            stats = pixel_statistics(end, (27, 32, 41))
            print("end screenshot:", json.dumps({k: round(v, 3) for k, v in stats.items()}))
            if stats["off_background"] < 0.5 or stats["luminance_std"] < 8 or stats["robot_share"] < 0.002:
                failures.append(f"the screenshot after playing looks blank: {stats}")
            evaluate("document.getElementById('camera').value = 'orbit',"
                     "document.getElementById('camera').dispatchEvent(new Event('change')),"
                     f"replay.seek({frames // 2}), true")
            time.sleep(0.5)
            screenshot("replay-orbit.png")
        time.sleep(0.2)
        browser.call("Runtime.evaluate", {"expression": "0"}, session=session)
    finally:
        browser.close()

    for event in browser.events:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.exceptionThrown":
            failures.append(f"exception: {params['exceptionDetails'].get('exception', {}).get('description') or params['exceptionDetails'].get('text')}")
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            failures.append("console error: " + " ".join(str(a.get("value", a.get("description"))) for a in params.get("args", [])))
        elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
            failures.append(f"log error: {params['entry'].get('text')}")
        elif method in ("Runtime.consoleAPICalled", "Log.entryAdded"):
            print(f"note: {method}: {json.dumps(params)[:300]}")

    if failures:
        print("FAILED:\n  " + "\n  ".join(failures))
        sys.exit(1)
    print(f"replay ok: {os.path.getsize(page)} bytes, no console error")


if __name__ == "__main__":
    main()
