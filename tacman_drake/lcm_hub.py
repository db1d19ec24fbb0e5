"""A loopback hub for LCM's ``tcpq://`` provider: two processes on one machine talk LCM through it
without multicast (``tacman-drake lcm-hub --port 7700``; tests start one in a thread).

It speaks the protocol of LCM's own hub (``lcm.lcm.TCPService``): on connect the hub sends
MAGIC_SERVER and the protocol version, the client sends MAGIC_CLIENT and its version; then
big-endian int32-framed PUBLISH (type, channel length, channel, data length, data), SUBSCRIBE and
UNSUBSCRIBE (type, channel-regex length, regex). Every published message is relayed to every client
(the publisher included) with a subscription whose regex matches the whole channel name. It binds
to 127.0.0.1 only. Run it in a process of its own: a DrakeLcm connecting from the process whose
thread runs the hub waits, in C++, on the GIL the hub needs to accept it.
"""

import re
import socket
import struct
import threading

from tacman_drake.validation import check_int

MAGIC_SERVER, MAGIC_CLIENT, VERSION = 0x287617FA, 0x287617FB, 0x0100
PUBLISH, SUBSCRIBE, UNSUBSCRIBE = 1, 2, 3
HOST = "127.0.0.1"


def _recv(sock, n: int) -> bytes:
    data = bytearray()
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("peer closed")
        data += chunk
    return bytes(data)


def _int(sock) -> int:
    return struct.unpack(">i", _recv(sock, 4))[0]


class _Client:
    def __init__(self, hub, sock):
        self.hub, self.sock = hub, sock
        self.patterns: list = []
        self.lock = threading.Lock()
        sock.sendall(struct.pack(">ii", MAGIC_SERVER, VERSION))

    def serve(self):
        try:
            if _int(self.sock) != MAGIC_CLIENT:
                return
            _int(self.sock)  # the client's protocol version
            while True:
                kind = _int(self.sock)
                channel = _recv(self.sock, _int(self.sock))
                if kind == PUBLISH:
                    self.hub.relay(channel, _recv(self.sock, _int(self.sock)))
                elif kind == SUBSCRIBE:
                    self.patterns.append(re.compile(channel.decode()))
                elif kind == UNSUBSCRIBE:
                    text = channel.decode()
                    self.patterns = [p for p in self.patterns if p.pattern != text]
        except (ConnectionError, OSError, struct.error):
            pass
        finally:
            self.hub.drop(self)

    def send(self, channel: bytes, data: bytes):
        name = channel.decode(errors="replace")
        if any(p.fullmatch(name) for p in self.patterns):
            frame = struct.pack(">ii", PUBLISH, len(channel)) + channel + struct.pack(">i", len(data)) + data
            with self.lock:
                try:
                    self.sock.sendall(frame)
                except OSError:
                    pass


class LcmHub:
    """The hub on ``127.0.0.1:port`` (0: a free port, see :attr:`url`); ``with LcmHub() as hub:``
    runs it in a daemon thread until the block ends."""

    def __init__(self, port: int = 0):
        port = check_int("LCM hub port", port, 0, 65535)
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._server.bind((HOST, port))
        except OSError as e:
            self._server.close()
            raise OSError(e.errno, f"LCM hub cannot listen on {HOST}:{port}: {e.strerror}") from None
        self._server.listen()
        self.port = self._server.getsockname()[1]
        self._clients: list = []
        self._lock = threading.Lock()
        self._thread = None

    @property
    def url(self) -> str:
        return f"tcpq://{HOST}:{self.port}"

    def relay(self, channel: bytes, data: bytes):
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            c.send(channel, data)

    def drop(self, client):
        with self._lock:
            if client in self._clients:
                self._clients.remove(client)
        try:
            client.sock.close()
        except OSError:
            pass

    def serve_forever(self):
        while True:
            try:
                sock, _ = self._server.accept()
            except OSError:  # closed
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(self, sock)
            with self._lock:
                self._clients.append(client)
            threading.Thread(target=client.serve, daemon=True).start()

    def start(self) -> "LcmHub":
        self._thread = threading.Thread(target=self.serve_forever, daemon=True)
        self._thread.start()
        return self

    def close(self):
        self._server.close()
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            self.drop(c)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()
