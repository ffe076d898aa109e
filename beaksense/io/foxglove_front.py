"""One port for both names of the Foxglove WebSocket subprotocol.

The ``foxglove-sdk`` server accepts a WebSocket handshake only if the client offers the
subprotocol ``foxglove.sdk.v1``; clients built before the SDK (Foxglove Studio,
Lichtblick 1.21 and older, tools on ``@foxglove/ws-protocol``) offer only the older name
``foxglove.websocket.v1`` and are refused with HTTP 400. The two names denote the same
protocol (the same JSON and binary messages; the SDK renamed it), so
:class:`SubprotocolFront` listens on the user's port, forwards each connection to the SDK
server on a loopback port, and rewrites the handshake of a client that offers only the
older name: the request names ``foxglove.sdk.v1``, the server's answer names
``foxglove.websocket.v1`` again (RFC 6455: a client fails a connection whose server picks
a subprotocol it did not offer). Every other byte passes unchanged, both ways; a client
offering ``foxglove.sdk.v1`` (with or without the older name) sees the SDK server as is.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
from typing import Any

#: The subprotocol the SDK server speaks, and its older name that the front also accepts.
SDK_SUBPROTOCOL = "foxglove.sdk.v1"
LEGACY_SUBPROTOCOL = "foxglove.websocket.v1"
#: Longest HTTP head (request or response) the front reads [bytes].
MAX_HEAD_BYTES = 64 * 1024
_PROTOCOL_HEADER = b"sec-websocket-protocol"


def offered_subprotocols(head: bytes) -> list[str]:
    """The subprotocols an HTTP request head offers (every ``Sec-WebSocket-Protocol``
    header, comma-separated tokens, in order)."""
    out: list[str] = []
    for line in head.split(b"\r\n")[1:]:
        name, sep, value = line.partition(b":")
        if sep and name.strip().lower() == _PROTOCOL_HEADER:
            out += [t.strip().decode("latin-1") for t in value.split(b",") if t.strip()]
    return out


def _with_protocol(head: bytes, protocol: str) -> bytes:
    """The head with its ``Sec-WebSocket-Protocol`` headers replaced by one naming
    ``protocol`` (in the place of the first)."""
    lines = head.split(b"\r\n")
    out: list[bytes] = []
    done = False
    for line in lines:
        name, sep, _ = line.partition(b":")
        if sep and name.strip().lower() == _PROTOCOL_HEADER and out:
            if not done:
                out.append(b"Sec-WebSocket-Protocol: " + protocol.encode("latin-1"))
                done = True
            continue
        out.append(line)
    return b"\r\n".join(out)


def legacy_only(head: bytes) -> bool:
    """Whether a request offers the older subprotocol name and not the SDK's."""
    offered = offered_subprotocols(head)
    return LEGACY_SUBPROTOCOL in offered and SDK_SUBPROTOCOL not in offered


async def _read_head(reader: asyncio.StreamReader) -> tuple[bytes, bytes]:
    """(head without its final blank line, bytes read past it); empty head at EOF."""
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = await reader.read(4096)
        if not chunk:
            return b"", buf
        buf += chunk
        if len(buf) > MAX_HEAD_BYTES and b"\r\n\r\n" not in buf:
            return b"", buf
    head, _, rest = buf.partition(b"\r\n\r\n")
    return head, rest


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    try:
        while True:
            data = await reader.read(65536)
            if not data:
                break
            writer.write(data)
            await writer.drain()
    except (ConnectionError, OSError):
        pass
    finally:
        with contextlib.suppress(ConnectionError, OSError, RuntimeError):
            if writer.can_write_eof():
                writer.write_eof()


def _nodelay(writer: asyncio.StreamWriter) -> None:
    sock = writer.get_extra_info("socket")
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


class SubprotocolFront:
    """Listen on ``sock`` and forward each connection to ``127.0.0.1:backend_port``.

    Parameters
    ----------
    sock : socket.socket
        A bound, listening TCP socket (the port the user asked for).
    backend_port : int
        The loopback port of the SDK server.

    The front runs an asyncio loop in a daemon thread; :meth:`stop` ends it.
    """

    def __init__(self, sock: socket.socket, backend_port: int) -> None:
        self.sock = sock
        self.backend_port = int(backend_port)
        #: Connections accepted, and those whose handshake was rewritten.
        self.connections = 0
        self.legacy_connections = 0
        self._loop = asyncio.new_event_loop()
        self._tasks: set[asyncio.Task[Any]] = set()
        self._server: asyncio.base_events.Server | None = None
        started = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(started,), name="foxglove-front", daemon=True
        )
        self._thread.start()
        started.wait(10)

    @property
    def port(self) -> int:
        """The port the front listens on."""
        return int(self.sock.getsockname()[1])

    def _run(self, started: threading.Event) -> None:
        asyncio.set_event_loop(self._loop)

        async def serve() -> None:
            self._server = await asyncio.start_server(self._handle, sock=self.sock)

        self._loop.run_until_complete(serve())
        started.set()
        self._loop.run_forever()

    async def _handle(self, c_reader: asyncio.StreamReader, c_writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        b_writer: asyncio.StreamWriter | None = None
        try:
            self.connections += 1
            _nodelay(c_writer)
            head, rest = await _read_head(c_reader)
            if not head:
                return
            legacy = legacy_only(head)
            if legacy:
                self.legacy_connections += 1
                head = _with_protocol(head, SDK_SUBPROTOCOL)
            b_reader, b_writer = await asyncio.open_connection("127.0.0.1", self.backend_port)
            _nodelay(b_writer)
            b_writer.write(head + b"\r\n\r\n" + rest)
            await b_writer.drain()
            answer, rest = await _read_head(b_reader)
            if not answer:
                return
            if legacy and SDK_SUBPROTOCOL in offered_subprotocols(answer):
                answer = _with_protocol(answer, LEGACY_SUBPROTOCOL)
            c_writer.write(answer + b"\r\n\r\n" + rest)
            await c_writer.drain()
            await asyncio.gather(_pipe(c_reader, b_writer), _pipe(b_reader, c_writer))
        except (ConnectionError, OSError):
            pass
        finally:
            for w in (c_writer, b_writer):
                if w is not None:
                    with contextlib.suppress(ConnectionError, OSError, RuntimeError):
                        w.close()
            if task is not None:
                self._tasks.discard(task)

    def stop(self, wait_s: float = 1.0) -> None:
        """Stop listening; let the open connections finish for up to ``wait_s`` [s]
        (the SDK server has closed them), then end them and the loop."""
        if not self._thread.is_alive():
            return

        async def shutdown() -> None:
            if self._server is not None:
                self._server.close()
            tasks = list(self._tasks)
            if tasks:
                _, pending = await asyncio.wait(tasks, timeout=wait_s)
                for t in pending:
                    t.cancel()
                await asyncio.gather(*pending, return_exceptions=True)

        fut = asyncio.run_coroutine_threadsafe(shutdown(), self._loop)
        with contextlib.suppress(Exception):
            fut.result(wait_s + 5)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5)
        with contextlib.suppress(OSError):
            self.sock.close()


def listening_socket(host: str, port: int) -> socket.socket:
    """A TCP socket bound to ``host:port`` and listening (``""``, ``0.0.0.0`` or ``::``:
    every interface; ``::`` also takes IPv4 where the system allows it).

    Raises
    ------
    OSError
        The address cannot be bound (the port is busy, the host is not this machine's).
    """
    if host in ("", "0.0.0.0"):
        return socket.create_server(("0.0.0.0", port), family=socket.AF_INET)
    if host == "::":
        dual = socket.has_dualstack_ipv6()
        return socket.create_server(("::", port), family=socket.AF_INET6, dualstack_ipv6=dual)
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    family, _, _, _, addr = infos[0]
    return socket.create_server(addr, family=family)
