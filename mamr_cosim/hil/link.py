"""Serial link to the robot: pyserial transport, reader thread, decoder and frame log."""

import threading
import time

from ..errors import ConfigError, CosimError
from . import protocol as P

#: pyserial read timeout of the reader thread [s]; bounds how long close() waits
READ_TIMEOUT = 0.02
#: pyserial write timeout [s]
WRITE_TIMEOUT = 0.1


def _register_handlers():
    import serial

    if "mamr_cosim.hil" not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append("mamr_cosim.hil")


def open_serial(url, baudrate=250000):
    """``serial.serial_for_url`` with every read and write bounded by a timeout."""
    import serial

    _register_handlers()
    try:
        return serial.serial_for_url(url, baudrate=int(baudrate), timeout=READ_TIMEOUT,
                                     write_timeout=WRITE_TIMEOUT)
    except (serial.SerialException, OSError, ValueError) as exc:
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

    def __init__(self, path, header=()):
        self.path = path
        self._file = open(path, "w", buffering=1 << 16)
        self._t0 = time.perf_counter()
        self._file.write(f"# mamr-cosim HIL frame log, protocol version {P.PROTOCOL_VERSION}\n")
        for line in header:
            self._file.write(f"# {line}\n")

    def write(self, kind, text, now=None):
        now = time.perf_counter() if now is None else now
        self._file.write(f"{now - self._t0:.6f} {kind} {text}\n")

    def flush(self):
        if not self._file.closed:
            self._file.flush()

    def close(self):
        if not self._file.closed:
            self._file.close()


class Link:
    """A framed message link over a pyserial port, read by a background thread.

    Everything the reader thread learns is guarded by ``cond``; waiters use
    :meth:`wait` with a deadline, so no call blocks without a bound.
    """

    def __init__(self, url, baudrate=250000, log=None):
        self.url = url
        self.log = log
        self.decoder = P.FrameDecoder()
        self.cond = threading.Condition()
        self.error = None
        self.messages = []           # decoded since the last take()
        self.last_rx = None          # perf_counter of the last valid frame
        self.bad_since_valid = 0
        self.frames_rx = 0
        self.frames_tx = 0
        self.write_stalls = 0    # writes pyserial called timed out (see send)
        self.device_seq_gaps = 0
        self._last_dev_seq = None
        self._in_hand = False        # bytes read from the port, not yet decoded (waiting for cond)
        self._running = False
        self.port = open_serial(url, baudrate)
        self._running = True
        self._thread = threading.Thread(target=self._reader, name=f"hil-reader {url}", daemon=True)
        self._thread.start()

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
                with self.cond:
                    if self._running:
                        self.error = f"serial port '{self.url}' failed: {' '.join(str(exc).split())}"
                    self.cond.notify_all()
                return
            if not data:
                continue
            now = time.perf_counter()
            self._in_hand = True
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
        """Write one message; returns the perf_counter time it was written."""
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
        now = time.perf_counter()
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
        """Wait on ``cond`` (held by the caller) until notified or perf_counter ``until``."""
        left = until - time.perf_counter()
        if left > 0:
            self.cond.wait(left)

    def close(self):
        self._running = False
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(4 * READ_TIMEOUT + 0.1)
        try:
            self.port.close()
        except Exception:        # closing a port whose device vanished
            pass
        if self.log is not None:
            self.log.flush()
