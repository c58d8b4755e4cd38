"""Reading numeric CSV tables, and the plain CSV log (docs/calibration.md)."""

import csv
from pathlib import Path

from ..errors import ConfigError
from .logged_run import build_run

#: columns of a plain CSV log (docs/calibration.md)
CSV_COLUMNS = ("time", "F_d", "brake_1", "brake_2", "x", "y", "theta")


def read_table(path):
    """The header and the rows of numbers of a CSV file.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    tuple
        ``(header, rows)``: column names, and per row a list of floats.

    Raises
    ------
    ConfigError
        When the file cannot be read or is not a numeric table.
    """
    try:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            header = [h.strip() for h in next(reader, [])]
            rows = []
            for n, r in enumerate(reader, 2):
                if not r:
                    continue
                if len(r) != len(header):
                    raise ConfigError(f"'{path}' line {n} has {len(r)} fields, the header {len(header)}")
                try:
                    rows.append([float(v) for v in r])
                except ValueError:
                    raise ConfigError(f"'{path}' line {n} holds a value that is not a number") from None
    except OSError as exc:
        raise ConfigError(f"cannot read '{path}': {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"'{path}' is not a text CSV file") from None
    if not header:
        raise ConfigError(f"'{path}' is empty")
    return header, rows


def table_columns(path, header, rows, names):
    """The columns ``names`` of a table from :func:`read_table`, in that order.

    Parameters
    ----------
    path : str or Path
        The file (for the message).
    header : list of str
    rows : list of list of float
    names : sequence of str
        The columns wanted.

    Returns
    -------
    list of list of float
        One list per name.

    Raises
    ------
    ConfigError
        Naming the columns the table lacks.
    """
    missing = [n for n in names if n not in header]
    if missing:
        raise ConfigError(f"'{path}' lacks the column{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(missing)} that calibration needs")
    idx = [header.index(n) for n in names]
    return [[r[i] for r in rows] for i in idx]


def load_csv(path, lead=0.0):
    """A plain CSV log: columns ``time, F_d, brake_1, brake_2, x, y, theta``.

    Row k holds the pose measured at ``time`` and the command applied from that time
    to the next row's (docs/calibration.md).  Other columns are ignored.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    lead : float, optional
        The poses were sampled this long before their ``time`` [s].

    Returns
    -------
    LoggedRun
    """
    path = Path(path)
    header, rows = read_table(path)
    t, F, b1, b2, x, y, th = table_columns(path, header, rows, CSV_COLUMNS)
    cmd = list(zip(F, b1, b2, strict=True))
    return build_run(path.stem, str(path), t, cmd, list(zip(x, y, th, strict=True)), lead, {})
