"""pyserial URL handler ``vrobot://``: a virtual robot in a thread of this process.

``serial.serial_for_url("vrobot://?corrupt=0.05&seed=1")`` (after
``serial.protocol_handler_packages.append("mamr_cosim.hil")``, which the adapter does)
gives a port whose other end is a :class:`~mamr_cosim.hil.virtual.VirtualRobot`
running in real time.  Query options: ``drop``, ``corrupt``, ``delay`` (rates per
byte), ``delay_time`` [s], ``dir`` (both, tx, rx), ``stop_after`` [s], ``reset_at`` [s],
``seed``.  The robot's events are in ``port.events``.
"""

import array
import fcntl
import socket
import termios
import threading
import urllib.parse

from serial.serialutil import SerialException
from serial.urlhandler.protocol_socket import Serial as _SocketSerial

from .virtual import Faults, VirtualRobot

_FLOAT = {"drop", "corrupt", "delay", "delay_time", "stop_after", "reset_at"}

#: the robots of the ports opened in this process, newest last (tests look at their events)
OPENED = []


def parse_url(url):
    """Faults of a ``vrobot://`` URL."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "vrobot":
        raise SerialException(f"expected a vrobot:// URL, got {url!r}")
    kw = {}
    for key, values in urllib.parse.parse_qs(parts.query, keep_blank_values=True).items():
        value = values[-1]
        try:
            if key in _FLOAT:
                kw[key] = float(value)
            elif key == "seed":
                kw["seed"] = int(value)
            elif key == "dir":
                kw["direction"] = value
            else:
                raise SerialException(f"unknown vrobot:// option {key!r}")
        except ValueError:
            raise SerialException(f"vrobot:// option {key}={value!r} is not a number") from None
    try:
        return Faults(**kw)
    except ValueError as exc:
        raise SerialException(str(exc)) from None


class Serial(_SocketSerial):
    """A socket pair: this end is the port, the other end is served by the virtual robot."""

    def open(self):
        if self.is_open:
            raise SerialException("Port is already open.")
        faults = parse_url(self.portstr)
        ours, theirs = socket.socketpair()
        theirs.setblocking(False)
        self.events = []
        self._theirs = theirs

        def report(event, **data):
            self.events.append((event, data))

        self.robot = VirtualRobot(theirs.fileno(), faults=faults, report=report)
        OPENED.append(self)
        self._robot_thread = threading.Thread(target=self.robot.run, name="vrobot", daemon=True)
        self._robot_thread.start()
        self._socket = ours
        self._socket.setblocking(False)
        self.logger = None
        self.is_open = True
        self.reset_input_buffer()

    @property
    def in_waiting(self):
        """Bytes ready to read (the socket handler only says 0 or 1)."""
        if not self.is_open:
            return 0
        buf = array.array("i", [0])
        fcntl.ioctl(self._socket.fileno(), termios.FIONREAD, buf)
        return buf[0]

    def from_url(self, url):
        return url

    def close(self):
        # the socket handler's close() sleeps 0.3 s after shutdown; a socket pair needs no linger
        robot = getattr(self, "robot", None)
        if self.is_open:
            self.is_open = False
            sock, self._socket = self._socket, None
            if sock is not None:
                sock.close()
        if robot is not None:
            robot.stop()
            self._robot_thread.join(1.0)
            self._theirs.close()
            self.robot = None
