"""The one CSV writer of the project: records, results tables and exported columns.

Floats are written with ``repr`` so that they read back bit for bit; rows are
flushed every ``flush_rows`` rows and on :meth:`CsvWriter.close`, so a crash or
Ctrl-C keeps what was written.
"""

import csv
import os
from pathlib import Path

#: the csv module's default (excel) dialect, which :class:`CsvWriter` writes
_DELIMITER, _TERMINATOR = csv.excel.delimiter, csv.excel.lineterminator


def cell(value):
    """How a value is written: ``repr`` for floats (exact round trip), as it is otherwise."""
    return repr(value) if isinstance(value, float) else value


class CsvWriter:
    """Writes a header and rows to a CSV file as they come.

    Parameters
    ----------
    path : str or Path
        File to write (its folder is created).
    columns : list of str
        The header row (not written when ``append`` is true).
    flush_rows : int, optional
        Flush after this many rows (and on :meth:`close`).
    append : bool, optional
        Append to an existing file instead of replacing it.
    """

    def __init__(self, path, columns, flush_rows=100, append=False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "a" if append else "w", newline="")
        self._writer = csv.writer(self._file)
        if not append:
            self._writer.writerow(columns)
        self._flush_rows = flush_rows
        self._pending = 0

    def write(self, row):
        """Append one row.

        Parameters
        ----------
        row : sequence
            One value per column.
        """
        self._writer.writerow([cell(v) for v in row])
        self._pending += 1
        if self._pending >= self._flush_rows:
            self._file.flush()
            self._pending = 0

    def write_numbers(self, row):
        """Append one row of Python numbers (``float``, ``int``, ``bool``): :meth:`write`'s text.

        A number's text is its ``repr`` (what :func:`cell` and the csv module give these
        types) and never needs quoting, so the line is the values' ``repr`` joined by the
        csv dialect's delimiter and ended by its line terminator, written without the csv
        module's per-field checks (the recorder's row at every step).

        Parameters
        ----------
        row : sequence
            One number per column.
        """
        self._file.write(_DELIMITER.join(map(repr, row)) + _TERMINATOR)
        self._pending += 1
        if self._pending >= self._flush_rows:
            self._file.flush()
            self._pending = 0

    def close(self):
        """Flush and close the file; safe to call twice."""
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
