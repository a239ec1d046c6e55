"""Draw a run in Rerun's web viewer, in a real headless Chromium, into a PNG.

    python scripts/screenshot_web.py runs/<name> shot.png [--size 1600x900] [--wait 60]

Serves the run with ``itnn view RUN --web`` on free loopback ports, opens the
printed URL in ``chromium --headless`` (the flags that work on this kind of
machine: no sandbox, no GPU, no background networking), waits ``--wait``
seconds for the viewer (WebAssembly) to load and draw, and saves the page
through the Chrome DevTools protocol (``Page.captureScreenshot``). Needs
``chromium`` (Debian: ``apt-get install chromium``). The DevTools socket is
spoken with the few lines of RFC 6455 below: no extra dependency.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _WebSocket:
    """A minimal text WebSocket client (RFC 6455), enough for the DevTools protocol."""

    def __init__(self, url: str) -> None:
        rest = url.split("://", 1)[1]
        hostport, path = rest.split("/", 1)
        host, port = hostport.split(":")
        self.sock = socket.create_connection((host, int(port)), timeout=600)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET /{path} HTTP/1.1\r\nHost: {hostport}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                "Sec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(head.decode(errors="replace"))
        self._id = 0

    def _recv_exact(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = self.sock.recv(n - len(buf))
            if not chunk:
                raise ConnectionError("DevTools socket closed")
            buf += chunk
        return buf

    def send(self, text: str) -> None:
        data = text.encode()
        mask = os.urandom(4)
        n = len(data)
        if n < 126:
            header = struct.pack("!BB", 0x81, 0x80 | n)
        elif n < 1 << 16:
            header = struct.pack("!BBH", 0x81, 0x80 | 126, n)
        else:
            header = struct.pack("!BBQ", 0x81, 0x80 | 127, n)
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def recv(self) -> str:
        parts = []
        while True:
            b1, b2 = self._recv_exact(2)
            n = b2 & 0x7F
            if n == 126:
                (n,) = struct.unpack("!H", self._recv_exact(2))
            elif n == 127:
                (n,) = struct.unpack("!Q", self._recv_exact(8))
            parts.append(self._recv_exact(n))
            if b1 & 0x80:
                return b"".join(parts).decode()

    def call(self, method: str, **params: object) -> dict:
        self._id += 1
        self.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.recv())
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=15)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)


def screenshot(run: Path, out: Path, *, size: str, wait: float) -> None:
    w, h = (int(v) for v in size.split("x"))
    grpc, web, devtools = _free_port(), _free_port(), _free_port()
    cmd = [sys.executable, "-m", "itnn_mujoco.cli", "view", str(run), "--web"]
    server = subprocess.Popen(
        [*cmd, "--port", str(grpc), "--web-port", str(web)],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    profile = Path(tempfile.mkdtemp(prefix="itnn-chromium-"))
    browser = None
    try:
        url = None
        while url is None:
            line = server.stdout.readline()
            if not line:
                raise SystemExit("itnn view exited before serving")
            url = next((t for t in line.split() if t.startswith("http://")), None)
        browser = subprocess.Popen(
            ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={profile}", f"--window-size={w},{h}",
             f"--remote-debugging-port={devtools}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
        )  # fmt: skip
        end = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{devtools}/json/list") as r:
                    page = next(t for t in json.load(r) if t["type"] == "page")
                break
            except (OSError, StopIteration):
                if time.monotonic() > end:
                    raise SystemExit("chromium did not start") from None
                time.sleep(0.3)
        ws = _WebSocket(page["webSocketDebuggerUrl"])
        ws.call("Emulation.setDeviceMetricsOverride", width=w, height=h, deviceScaleFactor=1,
                mobile=False)  # fmt: skip
        ws.call("Page.navigate", url=url)
        time.sleep(wait)
        shot = ws.call("Page.captureScreenshot", format="png")
        out.write_bytes(base64.b64decode(shot["data"]))
    finally:
        if browser is not None:
            _stop(browser)
        _stop(server)
        shutil.rmtree(profile, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--size", default="1600x900")
    ap.add_argument("--wait", type=float, default=60.0, help="seconds for the viewer to draw")
    args = ap.parse_args()
    t0 = time.perf_counter()
    screenshot(args.run, args.out, size=args.size, wait=args.wait)
    print(f"{args.out}: written in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
