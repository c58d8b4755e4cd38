"""A run folder that never lies: a new record replaces the old one only once the run has started.

The rule (the README's command table and run records): until the co-simulation has started
(every unit loaded, its parameters accepted, initialised), a run writes only into
``RUN_DIR/.incoming/`` (``system.json``, a HIL frame log opened during setup).  At the start
(:class:`RecordSwitch`, the first observer) the previous record is removed, every file of it
(``summary.json``, ``trajectory.csv``, figures, a frame log, ...), and the new run's files
move in; from then on the run writes into the folder itself (``trajectory.csv`` as it goes,
``summary.json`` at the end, also after an error or Ctrl-C).  So a folder always holds one
run, and a run that fails during setup (a bad port, an invalid parameter, an unreachable
Motive) leaves it as it was, its error the command's one line.  Subfolders (an SSP run's
``fmus/``) and the folder's ``.lock`` are kept.  Figures ``mamr-cosim plot`` wrote into the
folder are files of the record: a rerun that starts removes them with the rest.

Which folder a run writes (the command line, README "Run records"): ``--out OUT`` gives
``OUT/RUN``, replaced by a rerun as above; without ``--out`` a named scenario's run goes to
``runs/SCENARIO/RUN`` (the scenario's newest record), while a run whose task the command line
made (``--start``, ``--target``, ``--via``, ``--obstacle``) gets a new numbered folder,
``runs/NAME/NAME-N`` (:func:`claim_numbered`), so no such run replaces another's record or the
scenario's.
"""

import os
import re
import shutil
from pathlib import Path

from ..cosim.execution import Observer

__all__ = ["INCOMING", "RecordSwitch", "claim_numbered", "commit", "discard", "incoming", "release_if_empty"]

#: the subfolder a run writes into until it replaces the record
INCOMING = ".incoming"
#: files of the folder a record replacement keeps
KEEP = (".lock", INCOMING)


def claim_numbered(parent, name):
    """Create and return a new run folder ``parent/name-N``, N one more than the largest there.

    The folder is made with an exclusive ``mkdir``, so two runs started at once never get
    the same one; a folder a run claimed but never wrote is given back with
    :func:`release_if_empty`.

    Parameters
    ----------
    parent : Path
        Where the numbered folders are (created).
    name : str
        The run's name.

    Returns
    -------
    Path
    """
    parent = Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    pattern = re.compile(rf"{re.escape(name)}-(\d+)")
    taken = [int(m[1]) for p in parent.iterdir() if (m := pattern.fullmatch(p.name))]
    n = max(taken, default=0) + 1
    while True:
        folder = parent / f"{name}-{n}"
        try:
            os.mkdir(folder)
            return folder
        except FileExistsError:
            n += 1


def release_if_empty(folder):
    """Remove a run folder that holds nothing (a run that failed before it wrote its record).

    Parameters
    ----------
    folder : Path
        The folder; left as it is when it holds anything or is gone.
    """
    try:
        Path(folder).rmdir()
    except OSError:
        pass


def incoming(run_dir):
    """A fresh, empty ``RUN_DIR/.incoming`` for a new record (a stale one is removed).

    Parameters
    ----------
    run_dir : Path
        The run folder (held with :class:`~mamr_cosim.parking.run.RunFolderLock`).

    Returns
    -------
    Path
    """
    work = Path(run_dir) / INCOMING
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    return work


def commit(work, run_dir):
    """Make the record in ``work`` the run folder's: its files replace the old record's.

    Parameters
    ----------
    work : Path
        The :func:`incoming` folder.
    run_dir : Path
        The run folder.
    """
    run_dir = Path(run_dir)
    new = {p.name for p in work.iterdir()}
    for old in run_dir.iterdir():
        if old.name not in new and old.name not in KEEP and not old.is_dir():
            old.unlink()
    for name in sorted(new):
        (work / name).replace(run_dir / name)
    discard(work)


def discard(work):
    """Remove an :func:`incoming` folder and what it holds (the run never started)."""
    shutil.rmtree(work, ignore_errors=True)


class RecordSwitch(Observer):
    """At the run's start, :func:`commit` the staged record: the new run replaces the old one.

    Parameters
    ----------
    work : Path
        The :func:`incoming` folder.
    run_dir : Path
        The run folder.
    units : dict
        The execution's units; those with ``uses_run_dir`` are pointed at ``run_dir``.

    Attributes
    ----------
    switched : bool
        True once the run started and its record replaced the old one.
    """

    def __init__(self, work, run_dir, units):
        self.work = Path(work)
        self.run_dir = Path(run_dir)
        self.units = units
        self.switched = False

    def started(self, execution):
        """Replace the old record with the staged one.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        commit(self.work, self.run_dir)
        for unit in self.units.values():
            if unit.uses_run_dir:
                unit.attach_run_dir(self.run_dir)
        self.switched = True
