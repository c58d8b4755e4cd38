"""One driver per robot: a serial port (or PIL pty) in use is refused before a byte is written.

Before a run opens a local serial device it *claims* it (:func:`claim_port`):

1. the package's own lock: a file per device in a per-user runtime folder
   (``$XDG_RUNTIME_DIR/mamr-cosim``, else ``/tmp/mamr-cosim-UID``), named after the device's
   real path and held with ``flock`` for as long as the run has the port; it names the
   holder's pid, command and start time.  The kernel drops an ``flock`` when its holder
   dies, so a crashed run's lock is free again (its stale file is taken over);
2. other programs: a UUCP lock file of a live process (``/run/lock/LCK..NAME``, minicom's
   convention), an ``flock`` on the device itself (picocom, pyserial's ``exclusive=True``;
   the holder is read from ``/proc/locks``), or any other process with the device open
   (found in ``/proc/*/fd``; for a pseudo-terminal the processes holding its master side,
   the virtual robot or the PIL harness that made it, are its device, not a second user).

Then :func:`~mamr_cosim.hil.link.open_serial` opens the port with ``exclusive=True`` (an
``flock`` on the device, taken before pyserial changes any setting), which also stops a
second user that claims nothing but locks.  Every refusal is a :class:`PortInUse`, one line
naming the port and who holds it.  URLs (``socket://``, ``loop://``, ``vrobot://``) and
paths that are not character devices are not claimed.
"""

import errno
import fcntl
import json
import os
import shlex
import stat
import sys
import time
from pathlib import Path
from urllib.parse import quote

from ..errors import ConfigError

#: how much of a holder's command line a message quotes [characters]
COMMAND_CHARS = 160
#: folders of UUCP lock files (``LCK..ttyACM0``, the pid in ASCII), as minicom and cu write them
UUCP_LOCK_DIRS = ("/run/lock", "/var/lock")


class PortInUse(ConfigError):
    """A serial port another run or program holds; nothing was opened or written.

    Attributes
    ----------
    port : str
        The port as the user named it.
    holder : str
        Who holds it, as the message says (e.g. ``pid 812 (mamr-cosim run exp1 ...)``).
    """

    def __init__(self, port, holder, how="is in use by"):
        self.port, self.holder = port, holder
        super().__init__(f"serial port '{port}' {how} {holder}; refused before anything was sent to it "
                         f"(one run drives one robot: stop that one first)")


def device_path(url):
    """The real path of the local character device ``url`` names; None for a URL or anything else."""
    url = str(url)
    if "://" in url:
        return None
    real = os.path.realpath(url)
    try:
        return real if stat.S_ISCHR(os.stat(real).st_mode) else None
    except OSError:
        return None


def lock_dir():
    """The per-user folder of the package's port locks (created, mode 0700, when missing).

    Raises
    ------
    ConfigError
        The folder exists and is not a folder of this user.
    """
    run = os.environ.get("XDG_RUNTIME_DIR")
    base = Path(run) / "mamr-cosim" if run and os.path.isdir(run) else Path(f"/tmp/mamr-cosim-{os.getuid()}")
    try:
        base.mkdir(mode=0o700, exist_ok=True)
        st = os.lstat(base)
    except OSError as exc:
        raise ConfigError(f"cannot make the port lock folder '{base}': {exc.strerror}") from None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
        raise ConfigError(f"port lock folder '{base}' is not a folder of this user; remove it")
    return base


def lock_path(device):
    """The lock file of the device at real path ``device``."""
    return lock_dir() / f"{quote(device, safe='')}.lock"


def this_command():
    """How this process was started, as a lock names it (``mamr-cosim run exp1 ...``)."""
    argv = list(sys.argv) or ["python"]
    main = Path(argv[0])
    # the console script, or ``python -m mamr_cosim.cli`` (argv[0] is the package's __main__.py)
    ours = main.name == "mamr-cosim" or "mamr_cosim" in (main.parent.name, main.parent.parent.name)
    prog = "mamr-cosim" if ours else main.name
    return _one_line(shlex.join([prog, *argv[1:]]))


def _one_line(text):
    text = " ".join(str(text).split())
    return text if len(text) <= COMMAND_CHARS else text[:COMMAND_CHARS - 3] + "..."


def process_command(pid):
    """The command line of process ``pid`` from ``/proc`` (None when it cannot be read)."""
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return None
    parts = [p.decode(errors="replace") for p in raw.split(b"\0") if p]
    return _one_line(shlex.join(parts)) if parts else None


def describe(pid, command=None):
    """``pid N (command)``, the command read from ``/proc`` when not given."""
    command = command or process_command(pid)
    return f"pid {pid} ({command})" if command else f"pid {pid}"


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def holder(url):
    """Who holds the package's lock of the device ``url`` names now.

    Returns
    -------
    dict or None
        ``{"pid", "command", "since", "device"}`` of the holding run; None when the port is
        free (or not a local device).  A lock file whose holder died reads as free.  The lock is
        looked up in ``/proc/locks``, not tried: asking never makes a claim fail.
    """
    device = device_path(url)
    if device is None:
        return None
    path = lock_path(device)
    pids = flock_holders(path)
    if not pids:
        return None
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        fd = None
    try:
        info = _read_holder(fd) if fd is not None else None
    finally:
        if fd is not None:
            os.close(fd)
    if info is None or info.get("pid") not in pids:      # not written yet
        info = {"pid": pids[0], "command": process_command(pids[0]), "since": None, "device": device}
    return info


def _read_holder(fd):
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "null")
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def flock_holders(path):
    """Pids ``/proc/locks`` shows holding an ``flock`` on the file at ``path``."""
    try:
        st = os.stat(path)
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return []
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    pids = []
    for line in lines:
        f = line.split()
        if len(f) >= 6 and f[1] == "FLOCK" and f[5] == key and f[4].isdigit():
            pids.append(int(f[4]))
    return pids


def uucp_holder(device):
    """The live pid of a UUCP lock file (``/run/lock/LCK..ttyACM0``) of ``device``, or None."""
    name = device[5:] if device.startswith("/dev/") else os.path.basename(device)
    for folder in UUCP_LOCK_DIRS:
        try:
            text = Path(folder, "LCK.." + name.replace("/", "_")).read_text(errors="replace")
        except OSError:
            continue
        try:
            pid = int(text.split()[0])
        except (IndexError, ValueError):
            continue
        if pid > 0 and pid != os.getpid() and _alive(pid):
            return pid
    return None


def _fd_links():
    """(pid, fd, link target) of every open file descriptor this user may see in ``/proc``."""
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        pid = int(entry.name)
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                yield pid, fd, os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue


def _pty_index(pid, fd):
    try:
        for line in Path(f"/proc/{pid}/fdinfo/{fd}").read_text().splitlines():
            if line.startswith("tty-index:"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return None


def other_users(device):
    """Pids of other processes that have ``device`` open, besides the device side of a pty.

    For ``/dev/pts/N`` the processes holding the master of pty N (the virtual robot, the PIL
    harness: the robot's side of the wire) are left out.  Other users' processes are not
    visible without privileges.
    """
    me = os.getpid()
    pts = device.startswith("/dev/pts/") and device[9:].isdigit()
    index = int(device[9:]) if pts else None
    users, masters = set(), set()
    for pid, fd, target in _fd_links():
        if target == device:
            users.add(pid)
        elif pts and target in ("/dev/ptmx", "/dev/pts/ptmx") and _pty_index(pid, fd) == index:
            masters.add(pid)
    return sorted(users - masters - {me})


class PortClaim:
    """The package's lock of one serial device, held until :meth:`release`.

    Parameters
    ----------
    url : str
        The port as the user named it (messages quote it).
    device : str or None
        Its real path; None: nothing to claim (a URL), :meth:`release` does nothing.
    fd : int, optional
        The open, ``flock``-ed lock file.
    """

    def __init__(self, url, device=None, fd=None):
        self.url, self.device, self._fd = url, device, fd

    @property
    def held(self):
        return self._fd is not None

    def release(self):
        """Empty the lock file and drop the lock; safe to call twice."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            os.ftruncate(fd, 0)
        except OSError:
            pass
        finally:
            os.close(fd)          # closing drops the flock

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def claim_port(url, command=None):
    """Claim the serial device ``url`` names for this process, or refuse it in one line.

    Parameters
    ----------
    url : str
        Device path (symlinks resolved) or pyserial URL (not claimed).
    command : str, optional
        What the lock says holds it; default :func:`this_command`.

    Returns
    -------
    PortClaim

    Raises
    ------
    PortInUse
        Another run of this package (in this process or another) holds the port, or another
        program has it locked or open.
    ConfigError
        The lock folder is not usable.
    """
    url = str(url)
    device = device_path(url)
    if device is None:
        return PortClaim(url)
    path = lock_path(device)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    except OSError as exc:
        raise ConfigError(f"cannot open the port lock '{path}': {exc.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK):
            raise ConfigError(f"cannot lock '{path}': {exc.strerror}") from None
        raise PortInUse(url, _holder_text(holder(url))) from None
    claim = PortClaim(url, device, fd)
    try:
        # the holder's name first (a dead holder's is taken over), then the other programs' locks
        info = {"pid": os.getpid(), "command": command or this_command(),
                "since": time.strftime("%H:%M:%S %Z"), "device": device}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        _refuse_other_programs(url, device)
    except BaseException:
        claim.release()
        raise
    return claim


def check_port(url):
    """Refuse the port ``url`` names now if another run or program holds it (a claim is not taken).

    What :func:`claim_port` refuses, for a command line to check right after it has read its
    arguments, before it loads the rest of a system, so that a second run fails at once (the
    run's claim, when the plant unit starts, stays the binding one).

    Raises
    ------
    PortInUse
    """
    device = device_path(url)
    if device is None:
        return
    info = holder(url)
    if info is not None:
        raise PortInUse(str(url), _holder_text(info))
    _refuse_other_programs(str(url), device)


def _holder_text(info):
    """``pid N (command) since T`` of what :func:`holder` found (None: released meanwhile)."""
    if info is None:
        return "another mamr-cosim run"
    since = f" since {info['since']}" if info.get("since") else ""
    return describe(info["pid"], info.get("command")) + since


def _refuse_other_programs(url, device):
    pid = uucp_holder(device)
    if pid is not None:
        raise PortInUse(url, describe(pid), "is locked (UUCP lock file) by")
    pids = [p for p in flock_holders(device) if p != os.getpid()]
    if pids:
        raise PortInUse(url, describe(pids[0]), "is locked by")
    pids = other_users(device)
    if pids:
        raise PortInUse(url, ", ".join(describe(p) for p in pids[:3]), "is open in")


def busy_error(url, exc):
    """The :class:`PortInUse` for pyserial's failure to open or lock ``url`` exclusively, or None.

    pyserial raises ``SerialException`` with errno EAGAIN when ``exclusive=True`` finds an
    ``flock`` on the device, and the open fails with EBUSY when a program set TIOCEXCL.
    """
    code = getattr(exc, "errno", None)
    if code not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY):
        return None
    device = device_path(url) or str(url)
    pids = flock_holders(device) if code != errno.EBUSY else other_users(device)
    who = ", ".join(describe(p) for p in pids[:3]) or "another program"
    return PortInUse(url, who, "is locked by" if code != errno.EBUSY else "is held for exclusive use by")
