"""Sources and data the package ships beside its code: the firmware and the paper runs' references.

In a checkout they are the top-level ``firmware/`` and ``tests/reference/`` folders; a wheel
carries copies of both as package data under ``mamr_cosim/_shipped/`` (``setup.py`` maps them
there).  :func:`firmware_source` and :func:`reference_dir` return whichever this installation
has, the wheel's copy first.
"""

from pathlib import Path

from .errors import ConfigError

#: where a wheel puts the shipped folders (inside the installed package)
PACKAGED = Path(__file__).resolve().parent / "_shipped"
#: the checkout this package was imported from (the folder that holds ``mamr_cosim/``)
CHECKOUT = Path(__file__).resolve().parent.parent
#: the shipped folders: name under :data:`PACKAGED` -> path in a checkout, and the file that marks it
FOLDERS = {"firmware": ("firmware", "Makefile"), "reference": ("tests/reference", "manifest.json")}


def shipped(name):
    """The folder of shipped data ``name`` (``"firmware"`` or ``"reference"``) this installation has.

    Returns
    -------
    Path or None
        The wheel's copy when it holds the folder's marker file, else the checkout's, else None.
    """
    in_checkout, marker = FOLDERS[name]
    for folder in (PACKAGED / name, CHECKOUT / in_checkout):
        if (folder / marker).is_file():
            return folder
    return None


def is_packaged(folder):
    """True when ``folder`` is inside the installed package's shipped data (read-only for a user)."""
    return Path(folder).resolve().is_relative_to(PACKAGED)


def firmware_source():
    """The firmware's source folder (its ``Makefile``, ``mamr_hil/``, ``pil/``, ``test/``).

    Raises
    ------
    ConfigError
        Neither the wheel nor a checkout holds it.
    """
    folder = shipped("firmware")
    if folder is None:
        raise ConfigError(f"no firmware sources: neither {PACKAGED / 'firmware'} nor "
                          f"{CHECKOUT / 'firmware'} holds a Makefile (reinstall mamr-cosim)")
    return folder


def reference_dir():
    """The paper runs' reference folder ``mamr-cosim verify`` checks by default.

    Returns
    -------
    Path
        The shipped references (the wheel's, or the checkout's ``tests/reference``); in a checkout
        without them, ``tests/reference`` of the checkout, where ``verify --update`` creates them.
    """
    return shipped("reference") or CHECKOUT / FOLDERS["reference"][0]
