"""The NatNet client's socket side: the handshake with Motive, one receive thread, a source-address filter.

Connects like the SDK's clients do: NAT_CONNECT to the command port (default 1510), the
server info gives the bitstream version and the clock of the frame timestamps,
NAT_REQUEST_MODELDEF gives the rigid bodies.  Frames are received on one thread (a
``select`` over the command socket, which carries unicast frames, and the data socket
of a multicast group); a datagram from any other address than the named Motive host is
rejected and counted.
"""

import select
import socket
import threading
import time

from ..errors import ConfigError, CosimError
from . import natnet as N

CONNECT_TIMEOUT = 2.0        # server info, model definitions and the first tracked frame within [s]
CONNECT_RETRY = 0.25         # resend a request after [s]
KEEPALIVE = 1.0              # unicast keep-alive period [s]


class NatNetClient:
    """The socket side: handshake, one receive thread, source-address filter.

    Parameters
    ----------
    cfg : NatNetConfig
    clock : callable
        Monotonic seconds (receive times, hold and timeout logic).
    connect_timeout : float
        Server info and model definitions must come within this time [s].
    """

    def __init__(self, cfg, clock=time.monotonic, connect_timeout=CONNECT_TIMEOUT):
        self.cfg, self.clock, self.connect_timeout = cfg, clock, connect_timeout
        try:
            self.server_ip = socket.gethostbyname(cfg.host)
        except OSError:
            raise ConfigError(f"pose source '{cfg.url}': cannot resolve host '{cfg.host}'") from None
        self.where = f"Motive at {cfg.host}:{cfg.port}"
        self.info = None
        self.models = None
        self.tracker = None
        self.on_frame = None
        self.lock = threading.Lock()
        self.rejected = 0
        self.bad = 0
        self.errors = 0
        self.other = 0
        self._stop = threading.Event()
        self._thread = None
        self.data = None
        self.cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.cmd.bind((cfg.local or "0.0.0.0", 0))
        except OSError as exc:
            self.cmd.close()
            raise ConfigError(f"pose source '{cfg.url}': cannot bind to local={cfg.local}: "
                              f"{exc.strerror}") from None

    @property
    def local_address(self):
        """(ip, port) of the command socket (where unicast frames arrive)."""
        return self.cmd.getsockname()

    def _send(self, data):
        try:
            self.cmd.sendto(data, (self.server_ip, self.cfg.port))
        except OSError as exc:
            raise CosimError(f"cannot send to {self.where}: {exc.strerror}") from None

    def _request(self, request, answer, what):
        """Send ``request`` until a datagram of type ``answer`` comes from the server; its bytes."""
        give_up = self.clock() + self.connect_timeout
        while True:
            self._send(request)
            until = min(give_up, self.clock() + CONNECT_RETRY)
            while True:
                left = until - self.clock()
                if left <= 0:
                    break
                if not select.select([self.cmd], [], [], left)[0]:
                    continue
                data, addr = self.cmd.recvfrom(65535)
                if addr[0] != self.server_ip:
                    self.rejected += 1
                    continue
                try:
                    msg_id, _ = N.split_packet(data)
                except N.NatNetDecodeError:
                    self.bad += 1
                    continue
                if msg_id == answer:
                    return data
            if self.clock() >= give_up:
                raise CosimError(f"no {what} from {self.where} within {self.connect_timeout:g} s; is Motive "
                                 "streaming (Edit > Settings > Streaming: Broadcast Frame Data on), and is "
                                 "this host allowed through its firewall (UDP 1510/1511)?")

    def connect(self):
        """Server info and model definitions (blocking); returns self."""
        try:
            info = self._request(N.encode_connect(), N.NAT_SERVERINFO, "server info")
            self.info = N.decode_server_info(info)
        except N.NatNetDecodeError as exc:
            raise CosimError(f"{self.where} sent a server info this client cannot read: {exc}") from None
        major, minor = self.info.natnet_version[:2]
        if not N.MIN_MAJOR <= major <= N.MAX_MAJOR:
            raise CosimError(f"{self.where} streams NatNet {major}.{minor}; this client reads 3.0 to 4.x "
                             "(Motive 2.0 and later)")
        self.version = (major, minor)
        try:
            self.models = N.decode_model_definitions(
                self._request(N.encode_request(N.NAT_REQUEST_MODELDEF), N.NAT_MODELDEF, "model definitions"),
                self.version)
        except N.NatNetDecodeError as exc:
            raise CosimError(f"{self.where} sent model definitions this client cannot read: {exc}") from None
        if self.cfg.multicast:
            self._join(self.cfg.multicast, self.info.data_port)
        return self

    def _join(self, group, port):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((group, port))
            iface = socket.inet_aton(self.cfg.local or "0.0.0.0")
            s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(group) + iface)
        except OSError as exc:
            s.close()
            on = f" on {self.cfg.local}" if self.cfg.local else ""
            raise ConfigError(f"pose source '{self.cfg.url}': cannot join multicast group {group}:{port}"
                              f"{on}: {exc.strerror}") from None
        self.data = s

    def start(self):
        """Start the receive thread."""
        self._thread = threading.Thread(target=self._loop, name="natnet-client", daemon=True)
        self._thread.start()

    def _loop(self):
        socks = [s for s in (self.cmd, self.data) if s is not None]
        next_keepalive = self.clock() + KEEPALIVE
        while not self._stop.is_set():
            try:
                ready = select.select(socks, [], [], 0.05)[0]
            except (OSError, ValueError):
                return
            for s in ready:
                self._drain(s)
            if self.data is None and self.clock() >= next_keepalive:
                next_keepalive = self.clock() + KEEPALIVE
                try:
                    self.cmd.sendto(N.encode_request(N.NAT_KEEPALIVE), (self.server_ip, self.cfg.port))
                except OSError:
                    pass

    def _drain(self, s):
        for _ in range(256):
            try:
                data, addr = s.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            rx = self.clock()
            try:
                self._handle(data, addr, rx)
            except Exception:            # never out of the receive loop
                with self.lock:
                    self.errors += 1
            try:
                if not select.select([s], [], [], 0)[0]:
                    return
            except (OSError, ValueError):
                return

    def _handle(self, data, addr, rx):
        with self.lock:
            if addr[0] != self.server_ip:
                self.rejected += 1
                if self.tracker is not None:
                    self.tracker.rejected_packets += 1
                return
            try:
                msg_id, _ = N.split_packet(data)
                if msg_id != N.NAT_FRAMEOFDATA:
                    self.other += 1
                    return
                frame = N.decode_frame(data, self.version)
            except N.NatNetDecodeError:
                self.bad += 1
                if self.tracker is not None:
                    self.tracker.bad_packets += 1
                return
            if self.tracker is not None:
                self.tracker.feed(frame, rx)
            if self.on_frame is not None:
                self.on_frame(frame, rx)

    def close(self):
        """Stop the thread, say goodbye (unicast), close the sockets; safe to call twice."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        if self.cmd.fileno() >= 0 and self.info is not None and self.data is None:
            try:
                self.cmd.sendto(N.encode_request(N.NAT_DISCONNECT), (self.server_ip, self.cfg.port))
            except OSError:
                pass
        for s in (self.cmd, self.data):
            if s is not None:
                s.close()
