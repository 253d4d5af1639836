"""Live outputs of ``frog run``: frame records over WebSocket with a live page, images over TCP.

Both servers run an asyncio loop in a daemon thread and are fed from the pipeline's thread by
``publish``, which never blocks: every client has a bounded queue of whole frames, and when it
is full the oldest queued frame is dropped and counted. A slow or stuck client therefore loses
frames but never stalls the pipeline or the other clients. A client that connects late starts
at the newest frame. Both bind ``127.0.0.1`` unless told otherwise.

WebSocket protocol (:class:`LiveServer`, ``--serve HOST:PORT``)
----------------------------------------------------------------
One port serves both the page and the stream:

* ``GET /``, ``/app.js``, ``/style.css``: the live page (plain files from
  ``frogcli/resources/web``); any other plain HTTP path is a 404, another method a 405.
* ``ws://HOST:PORT/ws``: the stream. Messages from the client are read and ignored.

After the opening handshake the server sends, in this order:

1. one text message ``{"type": "hello", "protocol": 1, "frog_version": "0.1.0",
   "info": {...} | null}``, ``info`` being the dict last given to :meth:`LiveServer.set_info`
   (calibration / ground summary). When ``set_info`` is called again, connected clients get
   a new hello before their next frame.
2. per frame, one text message: the frame record of ``OUT/detections.jsonl`` with
   ``"type": "frame"`` added, followed, when the frame was published with a JPEG, by exactly
   one binary message: the JPEG of the annotated left image. The two messages of a frame are
   always consecutive; a dropped frame is dropped whole. A record that is not valid JSON
   (NaN, inf) is not sent and is logged.

The page reads ``info.camera``, ``info.ground.camera`` or ``info.rig.camera`` (``focal_px``,
``cx``, ``width``) to draw the field of view, and lists the other scalar entries. A client
that answers no ping for 20 s (every 20 s) is disconnected.

Image stream protocol (:class:`ImageStreamServer`, ``--stream-images HOST:PORT``)
--------------------------------------------------------------------------------
A plain TCP stream of messages, one per frame, each::

    b"FROG"                      4 bytes, magic
    header_length                uint32, big-endian
    header                       header_length bytes, UTF-8 JSON object
    jpeg                         header["jpeg_bytes"] bytes: the left image
    disparity                    header["disparity"]["bytes"] bytes (absent when null)

with the header::

    {"version": 1, "frame": 0, "timestamp": 0.1, "width": 1400, "height": 1024,
     ... (other keys given to publish),
     "jpeg_bytes": 81234,
     "disparity": {"width": 1400, "height": 1024, "dtype": "uint16", "scale": 16,
                   "bytes": 2867200, "encoding": "raw" | "zlib"} | null,
     "calibration": {...} | null}

The disparity is row-major uint16 little-endian holding ``round(disparity_px * 16)``, 0 where
invalid (``inf``, NaN, negative, below 1/32 px) and clipped at 65535; with
``"encoding": "zlib"`` the bytes are one zlib stream of that array. ``calibration`` is the dict
last given to :meth:`ImageStreamServer.set_calibration`, repeated in every header so that a
client needs no state. Bytes sent by the client are read and ignored.
"""

from __future__ import annotations

import asyncio
import errno
import json
import logging
import os
import socket
import struct
import threading
import zlib
from collections import deque
from dataclasses import dataclass, field
from importlib import resources
from types import TracebackType
from typing import Any, Self
from urllib.parse import urlsplit

import numpy as np
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from frogcli import __version__
from frogcli.errors import ConfigError

PROTOCOL_VERSION = 1
STREAM_MAGIC = b"FROG"
DISPARITY_SCALE = 16
WS_PATH = "/ws"
_WEB_FILES = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/style.css": ("style.css", "text/css; charset=utf-8"),
}
_HELLO = object()  # queued before a client's next frame when its hello is due
_START_TIMEOUT_S = 10.0
_CLOSE_TIMEOUT_S = 5.0
_CLOSE_GRACE_S = 1.0  # for clients to finish the closing handshake; then they are cut

# the servers log through this logger (websockets' handshake errors, failed handlers); a library
# never prints, so nothing reaches stderr unless the application configures logging
_log = logging.getLogger(__name__)
_log.addHandler(logging.NullHandler())


def parse_address(text: str, option: str = "--serve") -> tuple[str, int]:
    """Split ``HOST:PORT`` (``[::1]:PORT`` for IPv6; ``:PORT`` means ``127.0.0.1``).

    Raises
    ------
    ConfigError
        No port, a port that is not an integer in 0-65535.
    """
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or int(port) > 65535:
        raise ConfigError(f"{option} {text}: expected HOST:PORT with a port in 0-65535, "
                          "e.g. 127.0.0.1:8765")
    host = host.strip("[]") or "127.0.0.1"
    return host, int(port)


@dataclass(eq=False)
class _Client:
    """One connected client: its queue (guarded by the server's lock) and counters."""

    peer: str
    wake: asyncio.Event
    queue: deque = field(default_factory=deque)
    sent: int = 0
    dropped: int = 0
    hello_pending: bool = False


class _StreamServer:
    """The shared part: the loop thread, the clients' bounded queues, stats and closing.

    Subclasses define :meth:`_listen` (create the asyncio server, return it) and call
    :meth:`_attach`, :meth:`_pump` and :meth:`_detach` from their connection handler.
    """

    _option = ""

    def __init__(self, host: str, port: int, queue_size: int) -> None:
        if queue_size < 1:
            raise ValueError(f"queue_size must be >= 1, got {queue_size}")
        self.host = host
        self.port = port
        self.queue_size = queue_size
        self._lock = threading.Lock()
        self._clients: list[_Client] = []
        self._latest: Any = None
        self._sent_gone = 0
        self._dropped_gone = 0
        self._wake_pending = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._server: Any = None
        self._address: tuple[str, int] | None = None
        self._closed = False

    # -- life cycle -------------------------------------------------------------------------
    def start(self) -> None:
        """Bind and listen now, then serve from a daemon thread.

        Raises
        ------
        ConfigError
            The address cannot be listened on (port in use, no permission, unknown host).
        RuntimeError
            Started twice or after :meth:`close`.
        """
        if self._thread is not None or self._closed:
            raise RuntimeError(f"{type(self).__name__} can be started once")
        where = f"{self._option} {self.host}:{self.port}"
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"{where}: the port must be in 0-65535")
        loop = asyncio.new_event_loop()
        thread = threading.Thread(target=self._run, args=(loop,), daemon=True,
                                  name=f"frog-{type(self).__name__}")
        thread.start()
        listening = asyncio.run_coroutine_threadsafe(self._listen(), loop)
        try:
            server = listening.result(_START_TIMEOUT_S)
        except BaseException as exc:
            listening.cancel()
            loop.call_soon_threadsafe(loop.stop)
            thread.join(_CLOSE_TIMEOUT_S)
            if not isinstance(exc, OSError):
                raise
            # asyncio wraps bind errors in a long message: name the errno's reason alone
            if isinstance(exc, TimeoutError):
                reason = f"no answer within {_START_TIMEOUT_S:.0f} s"
            elif isinstance(exc, socket.gaierror) or not exc.errno:
                reason = exc.strerror or str(exc)
            else:
                reason = os.strerror(exc.errno)
            fix = ("choose another host" if isinstance(exc, socket.gaierror)
                   or exc.errno == errno.EADDRNOTAVAIL else "choose another port")
            raise ConfigError(f"{where}: cannot listen ({reason}): {fix}") from None
        self._server, self._loop, self._thread = server, loop, thread
        self._address = tuple(server.sockets[0].getsockname()[:2])

    @property
    def address(self) -> tuple[str, int]:
        """``(host, port)`` as bound (port 0 becomes the ephemeral port chosen by the OS)."""
        if self._address is None:
            raise RuntimeError(f"{type(self).__name__} is not started")
        return self._address

    def close(self) -> None:
        """Close every client and the server, stop the loop thread. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        loop, thread = self._loop, self._thread
        if loop is None or thread is None:
            return
        try:
            asyncio.run_coroutine_threadsafe(self._shutdown(), loop).result(_CLOSE_TIMEOUT_S)
        except TimeoutError:
            _log.warning("%s: clients did not close within %.0f s", self._option,
                         _CLOSE_TIMEOUT_S)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(_CLOSE_TIMEOUT_S)

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- stats ------------------------------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Counters since :meth:`start`.

        Returns
        -------
        dict
            ``{"clients": connected now, "sent": frames sent, "dropped": frames dropped,
            "per_client": [{"peer": "ip:port", "sent", "dropped", "queued"}]}``; the totals
            include clients that have gone.
        """
        with self._lock:
            per = [{"peer": c.peer, "sent": c.sent, "dropped": c.dropped,
                    "queued": len(c.queue)} for c in self._clients]
            return {"clients": len(per),
                    "sent": self._sent_gone + sum(p["sent"] for p in per),
                    "dropped": self._dropped_gone + sum(p["dropped"] for p in per),
                    "per_client": per}

    # -- the publishing side (any thread) ---------------------------------------------------
    def _offer(self, item: Any) -> None:
        """Queue ``item`` for every client (dropping their oldest when full); never blocks."""
        with self._lock:
            if self._closed:
                return
            self._latest = item
            for client in self._clients:
                if len(client.queue) >= self.queue_size:
                    client.queue.popleft()
                    client.dropped += 1
                client.queue.append(item)
            wake = bool(self._clients) and not self._wake_pending
            if wake:
                self._wake_pending = True
        if wake:
            # one callback however many frames arrive while the loop is busy
            self._call_soon(self._wake_all)

    def _call_soon(self, callback: Any) -> None:
        """Schedule ``callback`` in the loop thread unless :meth:`close` has stopped it."""
        try:
            self._loop.call_soon_threadsafe(callback)
        except RuntimeError:
            # closed by another thread between our check and this call: nothing to wake
            pass

    # -- the loop thread --------------------------------------------------------------------
    @staticmethod
    def _run(loop: asyncio.AbstractEventLoop) -> None:
        asyncio.set_event_loop(loop)
        try:
            loop.run_forever()
        finally:
            pending = asyncio.all_tasks(loop)
            for task in pending:
                task.cancel()
            loop.run_until_complete(asyncio.gather(*pending, return_exceptions=True))
            loop.close()

    def _wake_all(self) -> None:
        with self._lock:
            self._wake_pending = False
            clients = list(self._clients)
        for client in clients:
            client.wake.set()

    def _attach(self, peer: str, hello: bool = False) -> _Client:
        """Register a client; it starts with its hello (if ``hello``), then the newest frame."""
        client = _Client(peer, asyncio.Event(), hello_pending=hello)
        with self._lock:
            if self._latest is not None:
                client.queue.append(self._latest)
            self._clients.append(client)
        if hello or client.queue:
            client.wake.set()
        return client

    def _detach(self, client: _Client) -> None:
        with self._lock:
            self._clients.remove(client)
            self._sent_gone += client.sent
            self._dropped_gone += client.dropped

    def _next(self, client: _Client) -> Any:
        """The next thing to send to ``client``: ``_HELLO``, a queued frame, or ``None``."""
        with self._lock:
            if client.hello_pending:
                client.hello_pending = False
                return _HELLO
            return client.queue.popleft() if client.queue else None

    async def _pump(self, client: _Client, send: Any) -> None:
        """Send ``client`` its queue as it fills, until cancelled or the peer goes.

        ``send(item)`` is a coroutine that sends one item whole and says whether it did.
        """
        while True:
            await client.wake.wait()
            client.wake.clear()
            while (item := self._next(client)) is not None:
                if await send(item) and item is not _HELLO:
                    with self._lock:
                        client.sent += 1

    @staticmethod
    async def _until_first(*aws: Any) -> None:
        """Run ``aws`` until one ends, cancel the others; log errors other than the peer's."""
        tasks = [asyncio.ensure_future(a) for a in aws]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            results = await asyncio.gather(*tasks, return_exceptions=True)
        for result in results:
            if isinstance(result, Exception) and not isinstance(
                    result, ConnectionClosed | ConnectionError):
                _log.error("live client failed", exc_info=result)

    async def _listen(self) -> Any:
        """Create and return the listening asyncio server (in the loop thread)."""
        raise NotImplementedError

    async def _shutdown(self) -> None:
        """Stop listening and close every client (in the loop thread)."""
        raise NotImplementedError


class _LiveFrame:
    """A published frame; its JSON text is made once, in the loop thread, when first sent
    (a record with 30 orientation pdfs takes ~13 ms to encode: not the pipeline's time)."""

    __slots__ = ("_text", "jpeg", "record")

    def __init__(self, record: dict[str, Any], jpeg: bytes | None) -> None:
        self.record = record
        self.jpeg = jpeg
        self._text: str | None = None

    def text(self) -> str:
        """The message; ``""`` (and one logged error) when the record is not valid JSON."""
        if self._text is None:
            try:
                self._text = json.dumps({**self.record, "type": "frame"}, allow_nan=False)
            except (TypeError, ValueError):
                _log.error("frame record %s cannot be sent as JSON", self.record.get("frame"),
                           exc_info=True)
                self._text = ""
        return self._text


class LiveServer(_StreamServer):
    """Frame records over WebSocket (``/ws``) and the live page (``/``) on one port.

    Parameters
    ----------
    host : str
        Address to bind; ``127.0.0.1`` keeps the stream on this machine.
    port : int
        TCP port; 0 picks a free one (see :attr:`address`).
    queue_size : int
        Frames queued per client before its oldest queued frame is dropped.

    Notes
    -----
    See the module docstring for the protocol. ``publish`` keeps a reference to the record
    and encodes it in the server's thread, so the caller must not change a record after
    publishing it (``frog run`` emits a new dict per frame).
    """

    _option = "--serve"

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, queue_size: int = 8) -> None:
        super().__init__(host, port, queue_size)
        self._hello = self._hello_text(None)
        web = resources.files("frogcli") / "resources" / "web"
        self._pages = {path: ((web / name).read_bytes(), kind)
                       for path, (name, kind) in _WEB_FILES.items()}
        self._connections: set[ServerConnection] = set()

    @staticmethod
    def _hello_text(info: dict[str, Any] | None) -> str:
        return json.dumps({"type": "hello", "protocol": PROTOCOL_VERSION,
                           "frog_version": __version__, "info": info}, allow_nan=False)

    def set_info(self, info: dict[str, Any]) -> None:
        """Set the calibration / ground summary sent in ``hello`` (now and to later clients).

        Raises
        ------
        ValueError
            ``info`` is not JSON-serialisable (NaN and inf included).
        """
        text = self._hello_text(info)
        with self._lock:
            self._hello = text
            clients = list(self._clients)
            for client in clients:
                client.hello_pending = True
        if clients:
            self._call_soon(self._wake_all)

    def publish(self, record: dict[str, Any], jpeg: bytes | None = None) -> None:
        """Queue one frame for every client; returns at once (never blocks, never raises
        for a slow client).

        Parameters
        ----------
        record : dict
            The frame record (``OUT/detections.jsonl`` line); ``"type": "frame"`` is added
            on the wire. JSON-serialisable without NaN or inf.
        jpeg : bytes or None
            The annotated left image, JPEG-encoded.
        """
        self._offer(_LiveFrame(record, jpeg))

    async def _listen(self) -> Server:
        return await serve(self._handle, self.host, self.port,
                           process_request=self._http, compression=None,
                           max_size=2**16, close_timeout=_CLOSE_GRACE_S, logger=_log)

    def _http(self, connection: ServerConnection, request: Request) -> Response | None:
        """Plain HTTP GETs: the page's files, 404 for anything but the WebSocket path."""
        path = urlsplit(request.path).path
        # websockets >= 17 hands over other methods too (earlier versions refuse them)
        if getattr(request, "method", "GET") != "GET":
            return connection.respond(405, "only GET is served here\n")
        if path == WS_PATH:
            return None
        if path not in self._pages:
            return connection.respond(404, f"not found: {path} (the page is at /)\n")
        body, kind = self._pages[path]
        headers = Headers([("Content-Type", kind), ("Content-Length", str(len(body))),
                           ("Cache-Control", "no-store"), ("Connection", "close")])
        return Response(200, "OK", headers, body)

    async def _handle(self, connection: ServerConnection) -> None:
        host, port = connection.remote_address[:2]
        self._connections.add(connection)
        client = self._attach(f"{host}:{port}", hello=True)

        async def send(item: Any) -> bool:
            if item is _HELLO:
                await connection.send(self._hello)
                return True
            text = item.text()
            if not text:
                return False
            await connection.send(text)
            if item.jpeg is not None:
                await connection.send(item.jpeg)
            return True

        async def drain_incoming() -> None:
            async for _ in connection:
                pass

        try:
            await self._until_first(self._pump(client, send), drain_incoming())
        finally:
            self._detach(client)
            self._connections.discard(connection)

    async def _shutdown(self) -> None:
        self._server.close()
        try:
            await asyncio.wait_for(self._server.wait_closed(), _CLOSE_GRACE_S)
        except TimeoutError:
            # a client that does not read cannot take part in the closing handshake
            for connection in list(self._connections):
                connection.transport.abort()


def encode_disparity(disparity: np.ndarray) -> np.ndarray:
    """The stream's disparity: ``round(d * 16)`` as uint16, 0 where invalid.

    Parameters
    ----------
    disparity : (H, W) float array
        Disparity in pixels; ``inf``, NaN and negative values are invalid.

    Returns
    -------
    (H, W) uint16 array, little-endian
        Clipped at 65535 (4095.94 px).
    """
    d = np.asarray(disparity)
    if d.ndim != 2 or not np.issubdtype(d.dtype, np.floating):
        raise ValueError(f"disparity must be a (H, W) float array, got {d.dtype} {d.shape}")
    scaled = d.astype(np.float32) * np.float32(DISPARITY_SCALE)
    with np.errstate(invalid="ignore"):
        invalid = ~(scaled >= 0) | np.isinf(scaled)
    np.minimum(scaled, np.float32(65535), out=scaled)
    scaled[invalid] = 0
    return np.rint(scaled, out=scaled).astype("<u2")


def decode_disparity(header: dict[str, Any], payload: bytes) -> np.ndarray:
    """Invert the stream's disparity.

    Parameters
    ----------
    header : dict
        The message header's ``"disparity"`` entry.
    payload : bytes
        Its ``header["bytes"]`` bytes.

    Returns
    -------
    (H, W) float32 array
        Disparity (px), ``inf`` where invalid.
    """
    raw = zlib.decompress(payload) if header["encoding"] == "zlib" else payload
    codes = np.frombuffer(raw, dtype="<u2").reshape(header["height"], header["width"])
    out = codes.astype(np.float32) / np.float32(header["scale"])
    out[codes == 0] = np.inf
    return out


class _ImageFrame:
    """A published image frame; its bytes are made once, in the loop thread, when first sent
    (the uint16 conversion and zlib take ~10-100 ms per megapixel: not the pipeline's time)."""

    __slots__ = ("_parts", "compress", "disparity", "header", "jpeg")

    def __init__(self, header: dict[str, Any], jpeg: bytes, disparity: np.ndarray | None,
                 compress: bool) -> None:
        self.header = header
        self.jpeg = jpeg
        self.disparity = disparity
        self.compress = compress
        self._parts: list[bytes] | None = None

    def parts(self) -> list[bytes]:
        """The message: magic and header length + header, the JPEG, the disparity."""
        if self._parts is None:
            header = dict(self.header)
            payload = b""
            if self.disparity is None:
                header["disparity"] = None
            else:
                raw = encode_disparity(self.disparity).tobytes()
                payload = zlib.compress(raw, 1) if self.compress else raw
                h, w = self.disparity.shape
                header["disparity"] = {"width": w, "height": h, "dtype": "uint16",
                                       "scale": DISPARITY_SCALE, "bytes": len(payload),
                                       "encoding": "zlib" if self.compress else "raw"}
            text = json.dumps(header, allow_nan=False).encode("utf-8")
            self._parts = [STREAM_MAGIC + struct.pack(">I", len(text)) + text, self.jpeg]
            if payload:
                self._parts.append(payload)
        return self._parts


class ImageStreamServer(_StreamServer):
    """Left image, disparity, timestamp and calibration per frame over plain TCP.

    Parameters
    ----------
    host, port, queue_size
        As for :class:`LiveServer`.
    compress : bool
        Send the disparity as a zlib stream (level 1) instead of raw bytes.

    Notes
    -----
    The framing is in the module docstring; :func:`decode_disparity` reads the disparity back.
    ``publish`` keeps references to its arguments and converts them in the server's thread,
    so the caller must not change them after publishing (``frog run`` makes new ones per
    frame).
    """

    _option = "--stream-images"

    def __init__(self, host: str = "127.0.0.1", port: int = 8766, queue_size: int = 8,
                 compress: bool = False) -> None:
        super().__init__(host, port, queue_size)
        self.compress = compress
        self._calibration: dict[str, Any] | None = None
        self._writers: set[asyncio.StreamWriter] = set()

    def set_calibration(self, calibration: dict[str, Any]) -> None:
        """Set the ``"calibration"`` of every following header.

        Raises
        ------
        ValueError
            ``calibration`` is not JSON-serialisable (NaN and inf included).
        """
        json.dumps(calibration, allow_nan=False)
        self._calibration = calibration

    def publish(self, header_extra: dict[str, Any], jpeg: bytes,
                disparity: np.ndarray | None = None) -> None:
        """Queue one frame for every client; returns at once (never blocks).

        Parameters
        ----------
        header_extra : dict
            At least ``frame``, ``timestamp`` (s), ``width`` and ``height`` (px, the left
            image); every key goes into the header, JSON-serialisable.
        jpeg : bytes
            The left image, JPEG-encoded.
        disparity : (H, W) float array or None
            Disparity (px) of the left image, ``inf`` / NaN where invalid.

        Raises
        ------
        ValueError
            A required header key is missing, a reserved one is given, or the disparity is
            not a 2-D float array.
        """
        missing = [k for k in ("frame", "timestamp", "width", "height") if k not in header_extra]
        reserved = [k for k in ("version", "jpeg_bytes", "disparity", "calibration")
                    if k in header_extra]
        if missing or reserved:
            raise ValueError(f"header_extra: missing keys {missing}, reserved keys {reserved}")
        if disparity is not None and (disparity.ndim != 2
                                      or not np.issubdtype(disparity.dtype, np.floating)):
            raise ValueError(f"disparity must be a (H, W) float array, got "
                             f"{disparity.dtype} {disparity.shape}")
        header = {"version": PROTOCOL_VERSION, **header_extra, "jpeg_bytes": len(jpeg),
                  "calibration": self._calibration}
        self._offer(_ImageFrame(header, bytes(jpeg), disparity, self.compress))

    async def _listen(self) -> asyncio.Server:
        return await asyncio.start_server(self._handle, self.host, self.port)

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        host, port = writer.get_extra_info("peername")[:2]
        self._writers.add(writer)
        client = self._attach(f"{host}:{port}")

        async def send(item: _ImageFrame) -> bool:
            writer.writelines(item.parts())
            await writer.drain()
            return True

        async def drain_incoming() -> None:
            while await reader.read(4096):
                pass

        try:
            await self._until_first(self._pump(client, send), drain_incoming())
        finally:
            self._detach(client)
            self._writers.discard(writer)
            writer.transport.abort()

    async def _shutdown(self) -> None:
        self._server.close()
        for writer in list(self._writers):
            writer.transport.abort()
        await self._server.wait_closed()
