"""What a non-Python FMI host needs in its environment to run our (pythonfmu) FMUs.

A pythonfmu FMU's binary embeds CPython: it is not linked against libpython but
expects the Python C API symbols to be loaded already, and the interpreter it
starts must find its standard library.  So a host that is not Python needs

- ``LD_PRELOAD`` of the shared libpython of the same minor version the FMUs were
  built for (Linux; on Windows the python3X.dll must be on ``PATH``),
- ``PYTHONHOME`` = that Python's installation prefix (otherwise the embedded
  interpreter looks for its standard library next to the host's executable),
- nothing on ``PYTHONPATH`` for our FMUs: they carry pythonfmu and the model
  package in ``resources/``, and the model uses the standard library only.

:func:`export_lines` gives the shell lines for the current machine; they are enough
for a host started with ``env -i``.  On Linux with gcc the FMU's shim loads the runtime and
sets the home itself (from the Python the FMU was built with, or ``$MAMR_COSIM_LIBPYTHON``),
so these lines are for hosts whose Python lives elsewhere and for FMUs built without the shim.
"""

import os
import shlex
import sys
import sysconfig
from pathlib import Path

from ..errors import ConfigError


def libpython():
    """Path of the shared libpython of the running interpreter."""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    if not name or not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        raise ConfigError(f"this Python ({sys.executable}) is built without a shared libpython: a "
                          "non-Python FMI host cannot run pythonfmu FMUs with it; use a Python built "
                          "with --enable-shared")
    dirs = [sysconfig.get_config_var("LIBDIR"), Path(sys.base_prefix) / "lib",
            sysconfig.get_config_var("LIBPL")]
    for d in dirs:
        if d and (Path(d) / name).exists():
            return Path(d) / name
    raise ConfigError(f"cannot find {name} in {', '.join(str(d) for d in dirs if d)}")


def environment():
    """Variables a host started with an empty environment needs (name -> value)."""
    env = {"PYTHONHOME": str(Path(sys.base_prefix))}
    if sys.platform.startswith("linux"):
        env["LD_PRELOAD"] = str(libpython())
    elif sys.platform == "win32":
        env["PATH"] = os.pathsep.join([str(Path(sys.base_prefix)), "%PATH%"])
    elif sys.platform == "darwin":
        env["DYLD_INSERT_LIBRARIES"] = str(libpython())
    return env


def export_lines():
    """``export NAME=value`` lines for a POSIX shell (``set "NAME=value"`` for cmd on Windows)."""
    if sys.platform == "win32":
        return [f'set "{k}={v}"' for k, v in environment().items()]
    return [f"export {k}={shlex.quote(v)}" for k, v in environment().items()]
