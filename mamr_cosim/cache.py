"""The per-user cache: where built FMUs and the built firmware go, never the folder a user runs from.

``$MAMR_COSIM_CACHE`` when set, else ``$XDG_CACHE_HOME/mamr-cosim``, else
``~/.cache/mamr-cosim``.  Everything in it is built from sources on demand and keyed by a hash of
those sources, so removing the folder is always safe.  The standard library only.
"""

import os
from pathlib import Path

#: environment variable that overrides the cache folder
CACHE_ENV = "MAMR_COSIM_CACHE"


def cache_dir():
    """The cache folder (not created here).

    Returns
    -------
    Path
        ``$MAMR_COSIM_CACHE``, else ``$XDG_CACHE_HOME/mamr-cosim``, else ``~/.cache/mamr-cosim``
        (an empty or relative ``XDG_CACHE_HOME`` is ignored, as the XDG specification says).
    """
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "mamr-cosim"
