"""Serial link to the robot: pyserial transport, reader thread, decoder and frame log."""

import threading

from ..errors import ConfigError, CosimError
from . import protocol as P
from .clock import WALL_CLOCK
from .port_lock import busy_error, device_path

#: pyserial read timeout of the reader thread [s]; bounds how long close() waits
READ_TIMEOUT = 0.02
#: pyserial write timeout [s]
WRITE_TIMEOUT = 0.1


def _register_handlers():
    import serial

    if "mamr_cosim.hil" not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append("mamr_cosim.hil")


def open_serial(url, baudrate=250000):
    """``serial.serial_for_url`` with every read and write bounded by a timeout.

    A local device is opened with ``exclusive=True``: pyserial takes an ``flock`` on it before
    it changes any setting, and a port another process has locked is refused
    (:class:`~mamr_cosim.hil.port_lock.PortInUse`, naming the holder).  The package's own
    lock is :func:`~mamr_cosim.hil.port_lock.claim_port`, taken before this.
    """
    import serial

    _register_handlers()
    local = {"exclusive": True} if device_path(url) is not None else {}
    try:
        return serial.serial_for_url(url, baudrate=int(baudrate), timeout=READ_TIMEOUT,
                                     write_timeout=WRITE_TIMEOUT, **local)
    except (serial.SerialException, OSError, ValueError) as exc:
        busy = busy_error(url, exc) if local else None
        if busy is not None:
            raise busy from None
        msg = " ".join(str(exc).split())
        raise ConfigError(f"cannot open serial port '{url}': {msg}; give a device path or a pyserial URL "
                          f"(socket://HOST:PORT, loop://, vrobot://) or an .fmu file") from None


def _fmt(msg):
    vals = " ".join(f"{k}={v:.9g}" if isinstance(v, float) else f"{k}={v}" for k, v in msg.fields.items())
    return f"{msg.name} seq={msg.seq} ts={msg.timestamp} {vals}".rstrip()


class FrameLog:
    """Text log of the link, one event per line: ``time kind data``.

    Kinds: ``tx HEX MESSAGE...`` (a frame written), ``rx HEX`` (bytes read, as read),
    ``msg MESSAGE...`` (a frame decoded from them), ``sample K x y theta u omega ws1 ws2``
    (the outputs the adapter gave the master at communication point K) and ``note TEXT``.
    """

    def __init__(self, path, header=(), clock=WALL_CLOCK):
        self.path = path
        self.clock = clock
        self._file = open(path, "w", buffering=1 << 16)
        self._t0 = clock.now()
        self._file.write(f"# mamr-cosim HIL frame log, protocol version {P.PROTOCOL_VERSION}\n")
        for line in header:
            self._file.write(f"# {line}\n")

    def write(self, kind, text, now=None):
        now = self.clock.now() if now is None else now
        self._file.write(f"{now - self._t0:.6f} {kind} {text}\n")

    def flush(self):
        if not self._file.closed:
            self._file.flush()

    def close(self):
        if not self._file.closed:
            self._file.close()


def read_frame_log(path):
    """The events of a :class:`FrameLog` file, in order, with the received bytes decoded.

    Parameters
    ----------
    path : str or Path
        A ``frames.log``.

    Yields
    ------
    tuple
        ``(line, kind, data)``: the line number, and for ``tx`` the decoded frame written,
        for ``rx`` the list of frames the bytes completed (one decoder over the whole
        stream, as the link read it), for ``sample`` ``(K, [x, y, theta, ...])``, for
        ``note`` its text.  ``msg`` lines (the log's own decoding) are skipped.

    Raises
    ------
    ConfigError
        The file cannot be read, or a line is not a frame log line (its number in the
        message).  A consumer that refuses a line's content raises
        :func:`frame_log_error` with the same number.
    """
    try:
        lines = open(path).read().splitlines()
    except OSError as exc:
        raise ConfigError(f"cannot read frame log '{path}': {exc.strerror}") from None
    decoder = P.FrameDecoder()
    for n, line in enumerate(lines, 1):
        if not line or line.startswith("#"):
            continue
        parts = line.split(" ")
        try:
            kind = parts[1]
            if kind == "tx":
                data = P.decode_frame(bytes.fromhex(parts[2]))
            elif kind == "rx":
                data = list(decoder.feed(bytes.fromhex(parts[2])))
            elif kind == "sample":
                data = (int(parts[2]), [float(v) for v in parts[3:]])
            elif kind == "note":
                data = " ".join(parts[2:])
            else:
                continue
        except (IndexError, ValueError) as exc:
            raise frame_log_error(path, n, exc) from None
        yield n, kind, data


def frame_log_error(path, line, why):
    """The one-line error for line ``line`` of the frame log ``path``."""
    return ConfigError(f"frame log '{path}' line {line} is not a frame log line ({why})")


class Link:
    """A framed message link over a pyserial port, read by a background thread.

    Everything the reader thread learns is guarded by ``cond``; waiters use
    :meth:`wait` with a deadline, so no call blocks without a bound.  Times are the
    ``clock``'s (:mod:`mamr_cosim.hil.clock`); with a simulated clock there is no
    thread: the clock polls the port at each simulated instant.  ``open_port(url,
    baudrate)`` opens the port (default :func:`open_serial`; tests give an in-memory one).
    """

    def __init__(self, url, baudrate=250000, log=None, clock=WALL_CLOCK, open_port=open_serial):
        self.url = url
        self.log = log
        self.clock = clock
        self.decoder = P.FrameDecoder()
        self.cond = threading.Condition()
        self.error = None
        self.messages = []           # decoded since the last take()
        self.last_rx = None          # clock time of the last valid frame
        self.bad_since_valid = 0
        self.frames_rx = 0
        self.frames_tx = 0
        self.write_stalls = 0    # writes pyserial called timed out (see send)
        self.device_seq_gaps = 0
        self._last_dev_seq = None
        self._in_hand = False        # bytes read from the port, not yet decoded (waiting for cond)
        self._running = False
        self.port = open_port(url, baudrate)
        self._running = True
        self._thread = None
        if clock.realtime:
            self._thread = threading.Thread(target=self._reader, name=f"hil-reader {url}", daemon=True)
            self._thread.start()
        else:
            clock.add_reader(self._poll)

    @property
    def bad_frames(self):
        c = self.decoder.counters
        return c["crc_errors"] + c["framing_errors"] + c["invalid"] + c["overruns"]

    def _reader(self):
        port = self.port
        while self._running:
            try:
                data = port.read(max(1, port.in_waiting))
            except Exception as exc:          # pyserial raises SerialException, OSError, TypeError on close
                self._failed(exc)
                return
            if data:
                self._in_hand = True
                self._received(data, self.clock.now())

    def _poll(self):
        """The simulated clock's reader: take what the port holds now; True if there was any."""
        if not self._running:
            return False
        port = self.port
        try:
            n = port.in_waiting
            data = port.read(n) if n else b""
        except Exception as exc:          # as in _reader
            self._failed(exc)
            self._running = False
            return True
        if data:
            self._received(data, self.clock.now())
        return bool(data)

    def _failed(self, exc):
        with self.cond:
            if self._running:
                self.error = f"serial port '{self.url}' failed: {' '.join(str(exc).split())}"
            self.cond.notify_all()

    def _received(self, data, now):
        """Decode bytes read at ``now``, log them and wake the waiters."""
        with self.cond:
            self._in_hand = False
            bad = self.bad_frames
            msgs = self.decoder.feed(data)
            self.bad_since_valid += self.bad_frames - bad
            if self.log is not None:
                self.log.write("rx", data.hex(), now)
                for m in msgs:
                    self.log.write("msg", _fmt(m), now)
            for m in msgs:
                if self._last_dev_seq is not None and (m.seq - self._last_dev_seq) & 0xFFFF != 1:
                    self.device_seq_gaps += 1
                self._last_dev_seq = m.seq
            if msgs:
                self.frames_rx += len(msgs)
                self.last_rx = now
                self.bad_since_valid = 0
                self.messages.extend((now, m) for m in msgs)
                self.cond.notify_all()

    def send(self, msg):
        """Write one message; returns the clock time it was written."""
        import serial

        data = P.encode(msg)
        try:
            self.port.write(data)
        except serial.SerialTimeoutException:
            # pyserial checks its write timeout after os.write has taken the bytes, so a host
            # stall longer than WRITE_TIMEOUT reads as a timeout although the frame went out; a
            # port that really stopped taking bytes shows as a lost link (no answer) instead
            self.write_stalls += 1
        except (serial.SerialException, OSError) as exc:
            why = " ".join(str(exc).split())
            raise CosimError(f"serial port '{self.url}': write failed: {why}") from None
        now = self.clock.now()
        with self.cond:
            self.frames_tx += 1
            if self.log is not None:
                self.log.write("tx", f"{data.hex()} {_fmt(msg)}", now)
        return now

    def pending(self):
        """True when bytes wait in the port or in the reader thread's hands (it is late, not the device)."""
        if self._in_hand:
            return True
        try:
            return self.port.in_waiting > 0
        except Exception:        # a vanished device; the reader thread reports it
            return False

    def take(self):
        """Messages decoded since the last call, as (receive time, Message); hold ``cond``."""
        out, self.messages = self.messages, []
        return out

    def wait(self, until):
        """Wait on ``cond`` (held by the caller) until notified or the clock reads ``until``."""
        self.clock.wait(self.cond, until)

    def close(self):
        self._running = False
        th = self._thread
        if th is not None and th.is_alive() and th is not threading.current_thread():
            th.join(4 * READ_TIMEOUT + 0.1)
        try:
            self.port.close()
        except Exception:        # closing a port whose device vanished
            pass
        if self.log is not None:
            self.log.flush()
