"""Live outputs of `frog run`, for real on 127.0.0.1: the WebSocket stream and its page (also in
headless Chromium when installed), the TCP image stream with its framing, slow clients."""

from __future__ import annotations

import colorsys
import json
import shutil
import socket
import struct
import subprocess
import threading
import time
import urllib.error
import urllib.request
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from websockets.sync.client import connect

from frogcli.errors import ConfigError
from frogcli.io.live import (
    ImageStreamServer,
    LiveServer,
    decode_disparity,
    encode_disparity,
    parse_address,
)

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
TIMEOUT_S = 10.0


def von_mises_pdf(mean_deg: float, kappa: float) -> list[float]:
    a = np.radians(np.arange(360) - mean_deg)
    p = np.exp(kappa * np.cos(a))
    return [float(x) for x in p / p.sum()]


def make_record(i: int) -> dict:
    """A frame record as in SPEC.md: two tracks on the ground, one without."""
    track = {"box": [100.0 + i, 200.0, 60.0, 160.0], "window": [90.0, 170.0, 80.0, 213.3],
             "ground_stereo": None, "depth_m": None, "probability": 0.9,
             "orientation_deg": 90.0, "orientation_pdf": von_mises_pdf(90.0, 4.0)}
    tracks = [{**track, "id": 41, "ground": [-1.5, 8.0], "velocity": [0.4, 0.0], "age": 3 + i},
              {**track, "id": 57, "ground": [3.0, 15.0], "orientation_deg": 180.0,
               "orientation_pdf": von_mises_pdf(180.0, 2.0), "velocity": None, "age": 2},
              {**track, "id": 63, "ground": None, "velocity": None, "age": 1}]
    return {"frame": i, "frame_number": i + 1, "image": f"left/{i + 1:06d}.png",
            "timestamp": round(0.1 * i, 6), "width": 640, "height": 480, "tracks": tracks,
            "detections": [{k: v for k, v in t.items() if k not in ("id", "age", "velocity")}
                           for t in tracks],
            "timings_ms": {"read": 1.5, "rectify": 2.0, "disparity": 20.0, "classify": 30.0,
                           "track": 0.5, "total": 54.0}}


def make_jpeg(i: int, size: tuple[int, int] = (480, 640), noise: bool = False) -> bytes:
    """A real JPEG: a magenta box and the frame number on grey (or noise: a big file)."""
    h, w = size
    if noise:
        img = np.random.default_rng(i).integers(0, 256, (h, w, 3), dtype=np.uint8)
    else:
        img = np.full((h, w, 3), 60, np.uint8)
        cv2.rectangle(img, (100, 120), (300, 400), (255, 0, 255), -1)
        cv2.putText(img, str(i), (380, 200), cv2.FONT_HERSHEY_SIMPLEX, 3, (0, 255, 0), 5)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    return buf.tobytes()


def ws_url(server: LiveServer) -> str:
    host, port = server.address
    return f"ws://{host}:{port}/ws"


def recv_json(ws) -> dict:
    msg = ws.recv(timeout=TIMEOUT_S)
    assert isinstance(msg, str), f"expected a text message, got {type(msg)}"
    return json.loads(msg)


def wait_for(predicate, timeout: float = TIMEOUT_S) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError("condition not met in time")
        time.sleep(0.01)


@pytest.fixture
def live():
    server = LiveServer(port=0)
    server.start()
    yield server
    server.close()


# ---- WebSocket stream ----------------------------------------------------------------------

def test_hello_then_frames_and_jpegs_in_order(live: LiveServer) -> None:
    info = {"mode": "stereo", "ground": {"camera_height_m": 1.2, "pitch_deg": 8.0}}
    live.set_info(info)
    live.publish(make_record(0), make_jpeg(0))          # before anyone listens: the newest
    live.publish(make_record(1), make_jpeg(1))
    with connect(ws_url(live), open_timeout=TIMEOUT_S, close_timeout=1) as ws:
        hello = recv_json(ws)
        assert hello["type"] == "hello" and hello["info"] == info and hello["protocol"] == 1
        # a late client starts at the newest frame, not the first
        first = recv_json(ws)
        assert first == {"type": "frame", **make_record(1)}
        assert ws.recv(timeout=TIMEOUT_S) == make_jpeg(1)
        for i in range(2, 7):
            live.publish(make_record(i), make_jpeg(i) if i != 4 else None)
        for i in range(2, 7):
            record = recv_json(ws)
            assert record == {"type": "frame", **make_record(i)}
            if i != 4:      # a frame without a JPEG has no binary message
                jpeg = ws.recv(timeout=TIMEOUT_S)
                assert jpeg == make_jpeg(i)
                img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
                assert img.shape == (480, 640, 3)
        # new calibration info reaches connected clients before their next frame
        live.set_info({"mode": "mono-ground"})
        live.publish(make_record(7), make_jpeg(7))
        assert recv_json(ws) == {"type": "hello", "protocol": 1,
                                 "frog_version": hello["frog_version"],
                                 "info": {"mode": "mono-ground"}}
        assert recv_json(ws)["frame"] == 7
        assert ws.recv(timeout=TIMEOUT_S) == make_jpeg(7)
        # counted when the send returns, which can be after the client has the bytes
        wait_for(lambda: live.stats()["sent"] == 7)
        stats = live.stats()
        assert stats["clients"] == 1 and stats["dropped"] == 0
    wait_for(lambda: live.stats()["clients"] == 0)
    assert live.stats()["sent"] == 7     # totals keep the clients that left


def test_two_clients_both_receive(live: LiveServer) -> None:
    with (connect(ws_url(live), open_timeout=TIMEOUT_S, close_timeout=1) as a,
          connect(ws_url(live), open_timeout=TIMEOUT_S, close_timeout=1) as b):
        for ws in (a, b):
            assert recv_json(ws)["type"] == "hello"
        for i in range(5):
            live.publish(make_record(i), make_jpeg(i))
        for ws in (a, b):
            got = []
            for _ in range(5):
                got.append(recv_json(ws)["frame"])
                assert ws.recv(timeout=TIMEOUT_S) == make_jpeg(got[-1])
            assert got == [0, 1, 2, 3, 4]
        assert live.stats()["clients"] == 2


def raw_websocket(address: tuple[str, int]) -> socket.socket:
    """A client that completes the opening handshake and then never reads again."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.settimeout(TIMEOUT_S)
    sock.connect(address)
    sock.sendall(b"GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                 b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                 b"Sec-WebSocket-Version: 13\r\n\r\n")
    response = b""
    while b"\r\n\r\n" not in response:
        response += sock.recv(1)
    assert response.startswith(b"HTTP/1.1 101"), response
    return sock


def test_stuck_client_never_stalls_publish_nor_others() -> None:
    big = make_jpeg(0, (720, 960), noise=True)
    assert len(big) > 500_000
    with LiveServer(port=0, queue_size=4) as live:
        stuck = raw_websocket(live.address)
        stuck_peer = "{}:{}".format(*stuck.getsockname()[:2])
        wait_for(lambda: live.stats()["clients"] == 1)
        frames: list[int] = []
        with connect(ws_url(live), open_timeout=TIMEOUT_S, close_timeout=1,
                     max_size=2**21) as reader:
            assert recv_json(reader)["type"] == "hello"

            def read() -> None:
                while True:
                    msg = reader.recv(timeout=TIMEOUT_S)
                    if isinstance(msg, str):
                        frames.append(json.loads(msg)["frame"])
                        if frames[-1] == 499:
                            return

            thread = threading.Thread(target=read, daemon=True)
            thread.start()
            durations = []
            for i in range(500):
                t0 = time.perf_counter()
                live.publish(make_record(i), big)
                durations.append(time.perf_counter() - t0)
            thread.join(TIMEOUT_S)
            assert not thread.is_alive(), f"the reader got {len(frames)} frames, not the last"
        # 500 frames of 0.6 MB: publish only queues (~0.2 ms; the rare longer ones are the
        # shared machine's scheduling and the GIL, a blocked publish would never return)
        assert np.median(durations) < 0.002, np.median(durations)
        assert max(durations) < 0.5 and sum(durations) < 2.0, (max(durations), sum(durations))
        assert frames == sorted(frames) and frames[-1] == 499
        per = {c["peer"]: c for c in live.stats()["per_client"]}
        assert per[stuck_peer]["dropped"] >= 490    # it took a few frames, dropped the rest
        assert per[stuck_peer]["queued"] <= 4
        t0 = time.perf_counter()
        live.close()
        assert time.perf_counter() - t0 < 2.0      # closing waits ~1 s on the stuck one
        stuck.close()


def test_http_page_and_404(live: LiveServer) -> None:
    host, port = live.address
    base = f"http://{host}:{port}"
    with urllib.request.urlopen(base + "/", timeout=TIMEOUT_S) as r:
        assert r.status == 200 and r.headers["Content-Type"].startswith("text/html")
        page = r.read().decode()
    assert '<canvas id="bev">' in page and 'src="/app.js"' in page
    assert "http://" not in page and "https://" not in page     # no external URLs
    for path, kind in (("/app.js", "text/javascript"), ("/style.css", "text/css")):
        with urllib.request.urlopen(base + path, timeout=TIMEOUT_S) as r:
            assert r.headers["Content-Type"].startswith(kind)
            body = r.read().decode()
            assert body == (REPO / "frogcli/resources/web" / path[1:]).read_text()
            assert "http://" not in body and "https://" not in body
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(base + "/nope", timeout=TIMEOUT_S)
    assert err.value.code == 404
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(urllib.request.Request(base + "/", method="DELETE"),
                               timeout=TIMEOUT_S)
    assert err.value.code == 405


@pytest.mark.parametrize("kind", [LiveServer, ImageStreamServer])
def test_used_port_is_one_line_config_error(kind) -> None:
    with kind(port=0) as first:
        port = first.address[1]
        with pytest.raises(ConfigError) as err:
            kind(port=port).start()
    message = str(err.value)
    assert "\n" not in message
    option = "--serve" if kind is LiveServer else "--stream-images"
    assert message == (f"{option} 127.0.0.1:{port}: cannot listen (Address already in use): "
                       "choose another port")
    with pytest.raises(ConfigError, match="choose another host"):
        kind(host="no-such-host.invalid", port=0).start()


def test_close_is_idempotent_and_publish_after_close_is_ignored() -> None:
    server = LiveServer(port=0)
    server.close()                       # never started: nothing to do
    server = LiveServer(port=0)
    server.start()
    with connect(ws_url(server), open_timeout=TIMEOUT_S, close_timeout=1) as ws:
        assert recv_json(ws)["type"] == "hello"
        server.close()
        server.close()
        server.publish(make_record(0), make_jpeg(0))
        with pytest.raises(Exception):  # noqa: B017 - any ConnectionClosed flavour
            ws.recv(timeout=TIMEOUT_S)
    threads = [t.name for t in threading.enumerate()]
    assert "frog-LiveServer" not in threads
    with pytest.raises(RuntimeError):
        server.start()


def test_parse_address() -> None:
    assert parse_address("0.0.0.0:8765") == ("0.0.0.0", 8765)
    assert parse_address(":9000") == ("127.0.0.1", 9000)
    assert parse_address("[::1]:80") == ("::1", 80)
    for bad in ("8765", "host:", "host:http", "host:70000"):
        with pytest.raises(ConfigError, match="expected HOST:PORT"):
            parse_address(bad, "--stream-images")


# ---- TCP image stream ----------------------------------------------------------------------

def recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        assert chunk, "stream closed mid-message"
        buf += chunk
    return bytes(buf)


def recv_message(sock: socket.socket) -> tuple[dict, bytes, bytes]:
    """Parse one message as the protocol says (independently of the server's code)."""
    assert recv_exact(sock, 4) == b"FROG"
    (n,) = struct.unpack(">I", recv_exact(sock, 4))
    header = json.loads(recv_exact(sock, n).decode("utf-8"))
    jpeg = recv_exact(sock, header["jpeg_bytes"])
    disp = recv_exact(sock, header["disparity"]["bytes"]) if header["disparity"] else b""
    return header, jpeg, disp


def test_disparity_codes_by_hand() -> None:
    d = np.array([[1.0, 0.03, 0.04, 2.53125], [np.inf, np.nan, -2.0, 5000.0]], np.float32)
    codes = encode_disparity(d)
    assert codes.dtype == np.dtype("<u2")
    # 0.03 * 16 = 0.48 rounds to 0 (invalid), 0.04 * 16 = 0.64 to 1; clipped at 65535
    assert codes.tolist() == [[16, 0, 1, 40], [0, 0, 0, 65535]]
    back = decode_disparity({"width": 4, "height": 2, "scale": 16, "encoding": "raw"},
                            codes.tobytes())
    assert back[0, 0] == 1.0 and back[0, 3] == 2.5 and np.isinf(back[1, :3]).all()


@pytest.mark.parametrize("compress", [False, True])
def test_image_stream_framing_round_trip(compress: bool) -> None:
    rng = np.random.default_rng(3)
    calibration = {"focal_px": 500.0, "cx": 320.0, "cy": 240.0, "baseline_m": 0.12}
    with ImageStreamServer(port=0, compress=compress) as server:
        server.set_calibration(calibration)
        sock = socket.create_connection(server.address, timeout=TIMEOUT_S)
        wait_for(lambda: server.stats()["clients"] == 1)
        sent = []
        for i in range(3):
            disp = (rng.random((48, 64)) * 90).astype(np.float32)
            disp[rng.random((48, 64)) < 0.2] = np.inf
            disp[0, :5] = np.nan
            jpeg = make_jpeg(i, (48, 64))
            server.publish({"frame": i, "timestamp": 0.1 * i, "width": 64, "height": 48},
                           jpeg, disp if i != 1 else None)
            sent.append((jpeg, disp if i != 1 else None))
        for i, (jpeg, disp) in enumerate(sent):
            header, got_jpeg, payload = recv_message(sock)
            assert header["frame"] == i and header["timestamp"] == pytest.approx(0.1 * i)
            assert (header["width"], header["height"]) == (64, 48)
            assert header["calibration"] == calibration and header["version"] == 1
            assert got_jpeg == jpeg
            img = cv2.imdecode(np.frombuffer(got_jpeg, np.uint8), cv2.IMREAD_COLOR)
            assert img.shape == (48, 64, 3)
            if disp is None:
                assert header["disparity"] is None and payload == b""
                continue
            meta = header["disparity"]
            assert meta == {"width": 64, "height": 48, "dtype": "uint16", "scale": 16,
                            "bytes": len(payload), "encoding": "zlib" if compress else "raw"}
            raw = zlib.decompress(payload) if compress else payload
            codes = np.frombuffer(raw, "<u2").reshape(48, 64)
            valid = np.isfinite(disp)
            # hand-computed codes: round(d * 16), 0 where invalid
            assert np.array_equal(codes[valid], np.rint(disp[valid] * 16).astype(np.uint16))
            assert (codes[~valid] == 0).all()
            back = decode_disparity(meta, payload)
            coded = valid & (disp * 16 >= 0.5)     # below 1/32 px the code is 0: invalid
            assert np.abs(back[coded] - disp[coded]).max() <= 1 / 32 + 1e-6
            assert np.isinf(back[~coded]).all()
        sock.close()


def test_image_stream_stuck_client_drops() -> None:
    disp = np.full((480, 640), 12.5, np.float32)
    jpeg = make_jpeg(0, (480, 640), noise=True)
    with ImageStreamServer(port=0, queue_size=2) as server:
        stuck = socket.socket()
        stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stuck.connect(server.address)
        wait_for(lambda: server.stats()["clients"] == 1)
        t0 = time.perf_counter()
        for i in range(200):
            server.publish({"frame": i, "timestamp": 0.1 * i, "width": 640, "height": 480},
                           jpeg, disp)
        assert time.perf_counter() - t0 < 1.0
        reader = socket.create_connection(server.address, timeout=TIMEOUT_S)
        header, _, payload = recv_message(reader)       # a late client: the newest frame
        assert header["frame"] == 199 and len(payload) == 480 * 640 * 2
        stats = server.stats()
        assert stats["clients"] == 2 and stats["dropped"] >= 190
        reader.close()
        stuck.close()
    with pytest.raises(ValueError, match="missing keys"):
        server.publish({"frame": 0}, jpeg, disp)


# ---- the page in headless Chromium --------------------------------------------------------

def chromium(url: str, profile: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={profile}", "--virtual-time-budget=3000",
           *extra, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90, check=False)


def colour_share(img: np.ndarray, bgr: tuple[int, int, int], tol: int = 40) -> float:
    return float((np.abs(img.astype(int) - bgr).max(axis=2) <= tol).mean())


@pytest.mark.skipif(not CHROMIUM.exists(),
                    reason="headless browser test: /usr/bin/chromium is not installed "
                           "(make browser installs Debian's chromium)")
def test_page_in_headless_chromium(tmp_path: Path) -> None:
    jpegs = [make_jpeg(i) for i in range(10)]
    stop = threading.Event()
    with LiveServer(port=0) as live:
        live.set_info({"mode": "stereo", "ground": {
            "camera_height_m": 1.25, "pitch_deg": 9.0,
            "camera": {"focal_px": 500.0, "cx": 320.0, "width": 640}}})

        def keep_publishing() -> None:
            i = 0
            while not stop.is_set():
                live.publish(make_record(i), jpegs[i % len(jpegs)])
                i += 1
                stop.wait(0.05)

        publisher = threading.Thread(target=keep_publishing, daemon=True)
        publisher.start()
        try:
            host, port = live.address
            url = f"http://{host}:{port}/"
            shot = tmp_path / "live-page.png"
            size = "--window-size=1280,800"
            # one start of Chromium (~4 s here) gives both; a version that does not do both
            # at once gets a second start for the screenshot
            # on a loaded machine the virtual time budget can run out before the socket
            # delivers a frame: a fresh start then, at most three in all
            for attempt in range(3):
                dom = chromium(url, tmp_path / f"profile-{attempt}", "--dump-dom",
                               f"--screenshot={shot}", size)
                if dom.returncode != 0 or _text_of(dom.stdout, "frame").isdigit():
                    break
            if not shot.is_file():
                chromium(url, tmp_path / "profile-shot", f"--screenshot={shot}", size)
        finally:
            stop.set()
            publisher.join(TIMEOUT_S)
    html = dom.stdout
    assert dom.returncode == 0, dom.stderr[-2000:]
    frame = int(_text_of(html, "frame"))
    assert frame >= 2, "the page did not show a published frame number"
    assert _text_of(html, "state") in ("live", "no frames")
    # the records' timestamps are 0.1 s apart: 10 frames per second of stream time
    assert float(_text_of(html, "fps")) == pytest.approx(10.0, abs=0.6)
    assert _text_of(html, "ntracks") == "3"
    for track_id in (41, 57, 63):
        assert f'data-track="{track_id}"' in html
    assert "no ground" in html                       # track 63 is listed, not drawn
    assert "classify" in html and "54.0" in html     # the timings table
    assert "camera_height_m" in html                 # the hello's info
    assert shot.is_file(), "chromium wrote no screenshot"
    img = cv2.imread(str(shot))
    assert img.shape == (800, 1280, 3)
    # the annotated image (its magenta box) and the tracks' colours on the bird's-eye canvas
    assert colour_share(img, (255, 0, 255)) > 0.01
    for track_id in (41, 57):
        assert colour_share(img, _track_bgr(track_id), tol=25) > 2e-4, track_id
    artefacts = REPO / "out" / "test-artifacts"
    try:
        artefacts.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, artefacts / "live-page.png")
    except OSError:
        pass                                          # a read-only checkout keeps tmp_path's


def _text_of(html: str, element_id: str) -> str:
    """The text of the element with ``element_id`` in Chromium's dumped DOM."""
    start = html.index(f'id="{element_id}"')
    start = html.index(">", start) + 1
    return html[start:html.index("<", start)].strip()


def _track_bgr(track_id: int) -> tuple[int, int, int]:
    """The page's colour of a track: hsl(id * 137.508 mod 360, 78 %, 62 %), as BGR."""
    h = (track_id * 137.508) % 360 / 360
    r, g, b = colorsys.hls_to_rgb(h, 0.62, 0.78)
    return round(b * 255), round(g * 255), round(r * 255)
