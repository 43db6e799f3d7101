"""Check that a replay (``RUN.rrd``) renders in Rerun's web viewer, in headless Chromium.

    python tests/checks/browser_check.py RUN.rrd [--screenshot docs/replay.png] [--timeout 60]
    python tests/checks/browser_check.py RUN.mcap ...   # replays it to a temporary .rrd first

What it does:

1. serves the file with the web viewer of the installed rerun-sdk, bound to 127.0.0.1 only:
   ``rerun --serve-web --bind 127.0.0.1 --web-viewer-port W --port G RUN.rrd`` (free ports);
2. opens the viewer in headless Chromium (software rendering, fresh profile, no network
   services) and drives it over the DevTools protocol on 127.0.0.1 (a minimal websocket
   client below, standard library only);
3. takes a screenshot every few seconds until the 2-D view shows the recording: enough
   green (clean partitions) and red (modified partitions) pixels of the lander paths in the
   left part of the window, and an image that is not near-uniform (a loading screen is);
4. saves the last screenshot.

Exit codes: 0 the recording is visible, 1 it is not (or the viewer failed to start),
77 skipped: no Chromium (``/usr/bin/chromium``; Debian: ``apt-get install chromium``) or no
``rerun`` command.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import dataclasses
import http.client
import io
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
from pathlib import Path
from typing import Any

import numpy as np

SKIP = 77
CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome")
WINDOW = (1600, 900)
DEFAULT_TIMEOUT = 60.0
"""Seconds the default replay of a default tournament may take to show its paths (issue 32)."""


# -- a minimal websocket client for the DevTools protocol (RFC 6455, text frames) -------------


class _WebSocket:
    def __init__(self, host: str, port: int, path: str, timeout: float = 30.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        request = (
            f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        )
        self.sock.sendall(request.encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise OSError("DevTools websocket closed during the handshake")
            head += chunk
        status = head.split(b"\r\n", 1)[0]
        if b" 101 " not in status:
            raise OSError(f"DevTools websocket handshake failed: {status.decode(errors='replace')}")
        self.buf = head.split(b"\r\n\r\n", 1)[1]
        self.next_id = 0

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 20)
            if not chunk:
                raise OSError("DevTools websocket closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def send_text(self, text: str) -> None:
        payload = text.encode()
        header = bytearray([0x81])  # FIN + text
        n = len(payload)
        if n < 126:
            header.append(0x80 | n)
        elif n < 1 << 16:
            header.append(0x80 | 126)
            header += struct.pack(">H", n)
        else:
            header.append(0x80 | 127)
            header += struct.pack(">Q", n)
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(bytes(header) + mask + masked)

    def recv_text(self) -> str:
        parts: list[bytes] = []
        while True:
            b0, b1 = self._read(2)
            opcode = b0 & 0x0F
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read(8))[0]
            mask = self._read(4) if b1 & 0x80 else None
            data = self._read(n)
            if mask is not None:
                data = bytes(b ^ mask[i % 4] for i, b in enumerate(data))
            if opcode == 0x8:
                raise OSError("DevTools websocket closed by the browser")
            if opcode == 0x9:  # ping: answer nothing, Chromium does not require it
                continue
            if opcode in (0x0, 0x1, 0x2):
                parts.append(data)
                if b0 & 0x80:
                    return b"".join(parts).decode()

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        mid = self.next_id
        self.send_text(json.dumps({"id": mid, "method": method, "params": params}))
        while True:
            msg = json.loads(self.recv_text())
            if msg.get("id") == mid:
                if "error" in msg:
                    raise OSError(f"DevTools {method}: {msg['error']}")
                return msg.get("result", {})

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()


# -- helpers ------------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_port(port: int, deadline: float, proc: subprocess.Popen[Any]) -> bool:
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 1.0):
            return True
        time.sleep(0.25)
    return False


def _find_chromium(explicit: str | None) -> str | None:
    for cand in (explicit,) if explicit else CHROMIUM_CANDIDATES:
        path = cand if cand and os.path.isabs(cand) else shutil.which(cand or "")
        if path and os.access(path, os.X_OK):
            return path
    return None


def _find_rerun() -> list[str] | None:
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if os.access(exe, os.X_OK):
        return [exe]
    try:
        import rerun_cli  # noqa: F401
    except ImportError:
        return None
    return [sys.executable, "-m", "rerun_cli"]


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stop(proc: subprocess.Popen[Any] | None) -> None:
    """Stop a process we started and everything it started: `rerun` (a Python wrapper around
    the viewer binary) and `chromium` (a shell script) both run children, so the whole
    process group goes; each was started in a session of its own, its group id is its pid."""
    if proc is None:
        return
    pgid = proc.pid
    for sig, grace in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        if not _group_alive(pgid):
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(pgid, sig)
        end = time.monotonic() + grace
        while time.monotonic() < end and _group_alive(pgid):
            proc.poll()  # reap our direct child: a zombie still counts as a group member
            time.sleep(0.2)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(5)


def _pixels(png: bytes, mode: str) -> np.ndarray:
    from PIL import Image  # Pillow comes with matplotlib, a dependency of lfd-arena

    return np.asarray(Image.open(io.BytesIO(png)).convert(mode))


def analyse(png: bytes) -> dict[str, Any]:
    """Pixel statistics of a screenshot: green and red path pixels in the 2-D view (the left
    40 % of the window, below the top bar) and how uniform the whole image is."""
    img = _pixels(png, "RGB").astype(np.int16)
    h, w, _ = img.shape
    view = img[int(0.06 * h) : int(0.92 * h), : int(0.40 * w)]
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    green = int(np.count_nonzero((g > 140) & (g - r > 70) & (g - b > 50)))
    red = int(np.count_nonzero((r > 170) & (r - g > 100) & (r - b > 100)))
    gray = img.mean(axis=2)
    colors = len(np.unique(img.reshape(-1, 3) // 8, axis=0))
    return {
        "green_px": green,
        "red_px": red,
        "std": float(gray.std()),
        "colors": int(colors),
        "size": [int(w), int(h)],
    }


def frame_change(a: bytes, b: bytes) -> float:
    """Mean absolute pixel difference of two screenshots below the top bar (which shows a
    live latency counter)."""
    x = _pixels(a, "L").astype(np.float32)
    y = _pixels(b, "L").astype(np.float32)
    if x.shape != y.shape:
        return float("inf")
    top = int(0.06 * x.shape[0])
    return float(np.abs(x[top:] - y[top:]).mean())


def shows_recording(stats: dict[str, Any], min_px: int) -> bool:
    return (
        stats["green_px"] >= min_px
        and stats["red_px"] >= min_px
        and stats["std"] > 8.0
        and stats["colors"] > 40
    )


# -- the check ----------------------------------------------------------------------------------


class CheckFailed(Exception):
    """A step of the check failed; the message says which and where its log is."""


@dataclasses.dataclass
class Watch:
    """What the screenshots showed: ``first_s`` seconds from the page's opening to the first
    shot showing the paths (None: never), ``total_s`` to the last shot, its PNG and stats."""

    ok: bool
    first_s: float | None
    total_s: float
    png: bytes
    stats: dict[str, Any]


def _start_server(
    rerun_cmd: list[str], rrd: Path, work: Path
) -> tuple[subprocess.Popen[Any], int, int]:
    web_port, grpc_port = _free_port(), _free_port()
    env = dict(os.environ, RERUN_ANALYTICS="false")
    server = subprocess.Popen(
        [*rerun_cmd, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port",
         str(web_port), "--port", str(grpc_port), "--hide-welcome-screen", str(rrd)],
        stdin=subprocess.DEVNULL, stdout=(work / "rerun.log").open("wb"),
        stderr=subprocess.STDOUT, env=env, start_new_session=True,
    )  # fmt: skip
    return server, web_port, grpc_port


def _start_browser(chromium: str, url: str, work: Path) -> subprocess.Popen[Any]:
    profile = work / "profile"
    profile.mkdir()
    flags = [
        "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-default-apps", "--disable-extensions", "--no-default-browser-check",
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
        "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
    ]  # fmt: skip
    return subprocess.Popen(
        [chromium, *flags, url],
        stdin=subprocess.DEVNULL, stdout=(work / "chromium.log").open("wb"),
        stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip


def _devtools(browser: subprocess.Popen[Any], work: Path, timeout: float) -> _WebSocket:
    """The DevTools websocket of the browser's page; a call that takes more than ``timeout``
    s (a screenshot of a viewer swamped by data) raises ``TimeoutError``."""
    port_file = work / "profile" / "DevToolsActivePort"
    deadline = time.monotonic() + 60
    while not port_file.is_file() or not port_file.read_text().strip():
        if time.monotonic() > deadline or browser.poll() is not None:
            raise CheckFailed(f"Chromium did not start; see {work / 'chromium.log'}")
        time.sleep(0.25)
    devtools_port = int(port_file.read_text().split()[0])
    conn = http.client.HTTPConnection("127.0.0.1", devtools_port, timeout=10)
    conn.request("GET", "/json/list")
    pages = [p for p in json.loads(conn.getresponse().read()) if p.get("type") == "page"]
    conn.close()
    if not pages:
        raise CheckFailed("Chromium shows no page")
    ws_url = pages[0]["webSocketDebuggerUrl"]
    return _WebSocket("127.0.0.1", devtools_port, "/" + ws_url.split("/", 3)[3], timeout=timeout)


def _shot(ws: _WebSocket) -> bytes:
    return base64.b64decode(ws.call("Page.captureScreenshot", format="png")["data"])


def _watch(ws: _WebSocket, args: argparse.Namespace) -> Watch:
    """Shoot every ``interval`` s until the paths show (or ``timeout``), then until two shots
    agree (data may still be streaming in; at most ``settle`` s more)."""
    start = time.monotonic()
    first: float | None = None
    time.sleep(args.min_wait)
    while True:
        png = _shot(ws)
        stats = analyse(png)
        elapsed = time.monotonic() - start
        if not args.quiet:
            print(f"browser_check: {elapsed:5.1f} s: {json.dumps(stats)}", file=sys.stderr)
        if shows_recording(stats, args.min_pixels):
            first = elapsed
            break
        if elapsed > args.timeout:
            return Watch(False, None, elapsed, png, stats)
        time.sleep(args.interval)
    settle_end = time.monotonic() + args.settle
    prev = png
    while time.monotonic() < settle_end:
        time.sleep(args.interval)
        png = _shot(ws)
        change = frame_change(prev, png)
        if not args.quiet:
            print(f"browser_check: settling, change {change:.2f}", file=sys.stderr)
        if change < 0.5:
            break
        prev = png
    stats = analyse(png)
    return Watch(
        shows_recording(stats, args.min_pixels), first, time.monotonic() - start, png, stats
    )


def _report(watch: Watch, out: Path | None) -> str:
    s = watch.stats
    verdict = "shows the recording" if watch.ok else "does NOT show the recording"
    first = f"paths first shown after {watch.first_s:.1f} s, " if watch.first_s is not None else ""
    return (
        f"browser_check: {verdict}: {first}last shot after {watch.total_s:.0f} s: green "
        f"{s.get('green_px')} px, red {s.get('red_px')} px, std {s.get('std', 0):.1f}, "
        f"{s.get('colors')} colors; "
        + (f"screenshot {out}" if out is not None else "screenshot not kept (--screenshot PNG)")
    )


def _check(args: argparse.Namespace, chromium: str, rerun_cmd: list[str], work: Path) -> bool:
    rrd = Path(args.recording)
    if rrd.suffix == ".mcap":
        from recordings.replay import replay_to_rrd

        rrd = replay_to_rrd(rrd, work / (rrd.stem + ".rrd"), progress=False)
    if not rrd.is_file():
        raise CheckFailed(f"{rrd}: no such file")
    server: subprocess.Popen[Any] | None = None
    browser: subprocess.Popen[Any] | None = None
    ws: _WebSocket | None = None
    try:
        server, web_port, grpc_port = _start_server(rerun_cmd, rrd, work)
        if not _wait_port(web_port, time.monotonic() + 60, server):
            raise CheckFailed(f"the rerun web viewer did not start; see {work / 'rerun.log'}")
        proxy = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        url = f"http://127.0.0.1:{web_port}/?url={proxy}&renderer={args.renderer}"
        browser = _start_browser(chromium, url, work)
        ws = _devtools(browser, work, max(30.0, args.timeout))
        try:
            watch = _watch(ws, args)
        except TimeoutError:
            raise CheckFailed(
                f"the viewer did not answer a screenshot within {max(30.0, args.timeout):.0f} s"
            ) from None
        out = Path(args.screenshot) if args.screenshot else work / "replay.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(watch.png)
        kept = args.screenshot or args.keep or not watch.ok  # a passed check's work dir goes
        print(_report(watch, out if kept else None))
        return watch.ok
    finally:
        if ws is not None:
            ws.close()
        _stop(browser)
        _stop(server)


def run(args: argparse.Namespace) -> int:
    chromium = _find_chromium(args.chromium)
    if chromium is None:
        print("browser_check: skipped: no Chromium (apt-get install chromium)", file=sys.stderr)
        return SKIP
    rerun_cmd = _find_rerun()
    if rerun_cmd is None:
        print("browser_check: skipped: no `rerun` command (pip install rerun-sdk)", file=sys.stderr)
        return SKIP
    work = Path(tempfile.mkdtemp(prefix="lfd-browser-check-"))
    passed = False
    try:
        passed = _check(args, chromium, rerun_cmd, work)
    except (OSError, CheckFailed) as exc:
        print(f"browser_check: {exc}", file=sys.stderr)
    finally:
        if not args.keep:
            shutil.rmtree(work / "profile", ignore_errors=True)
            if passed:  # keep the logs of a failed check, they say why
                shutil.rmtree(work, ignore_errors=True)
            else:
                print(f"browser_check: logs in {work}", file=sys.stderr)
    return 0 if passed else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("recording", help="RUN.rrd (or RUN.mcap: replayed to a temporary .rrd first)")
    p.add_argument("--screenshot", metavar="PNG", help="where to save the screenshot")
    p.add_argument("--chromium", metavar="PATH", help="the Chromium binary (default: search)")
    p.add_argument("--renderer", default="webgl", choices=("webgl", "webgpu"),
                   help="the web viewer's renderer (webgl: works with the software renderer)")  # fmt: skip
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                   help="seconds to wait for the recording to show (counted from the page's "
                   "opening)")  # fmt: skip
    p.add_argument("--min-wait", type=float, default=3.0, help="seconds before the first shot")
    p.add_argument("--interval", type=float, default=2.0, help="seconds between shots")
    p.add_argument("--settle", type=float, default=60.0,
                   help="once the paths show, at most this many seconds more for the data "
                   "to finish streaming in (until two shots agree)")  # fmt: skip
    p.add_argument("--min-pixels", type=int, default=200,
                   help="green and red pixels needed in the 2-D view")  # fmt: skip
    p.add_argument("--keep", action="store_true", help="keep the browser profile and logs")
    p.add_argument("-q", "--quiet", action="store_true", help="only the final line")
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
