"""The one CSV writer of the project: records, results tables and exported columns.

Floats are written with ``repr`` so that they read back bit for bit; rows are
flushed every ``flush_rows`` rows and on :meth:`CsvWriter.close`, so a crash or
Ctrl-C keeps what was written.

A row of numbers (the recorder's, at every step) is the numbers' ``repr`` joined by commas.
Python's ``repr`` of a float (David Gay's shortest round trip, on big integers) costs
~0.6 us, so with the optional msgspec (``pip install 'mamr-cosim[fast]'``) the row is first
encoded as a JSON array by msgspec, in C: its floats are Ryu's shortest round-trip digits,
the digits ``repr`` gives, and where its notation is not ``repr``'s (exponents, fixed
notation below 1e-4, nan and inf, booleans, anything else but plain numbers) the row is
written by ``repr`` instead: the text is the same either way (:func:`number_line`).
"""

import csv
import os
from pathlib import Path

#: the csv module's default (excel) dialect, which :class:`CsvWriter` writes
_DELIMITER, _TERMINATOR = csv.excel.delimiter, csv.excel.lineterminator


#: the characters of a msgspec JSON array of numbers whose text is ``repr``'s (digits, point,
#: minus, the delimiter, the brackets): any other (an exponent, ``true``, ``null``) means not
_PLAIN = b"0123456789.-,[]"
#: msgspec writes 1e-5 <= |x| < 1e-4 in fixed notation (``0.00001``), repr with an exponent:
#: a text holding this anywhere goes to repr (one search; a number such as 10.00001 that
#: holds it too is written by repr as well, the same text)
_SMALL = b"0.0000"
_encode = None       # msgspec's JSON encoder once looked for; False: not installed


def _encoder():
    global _encode
    try:
        from msgspec.json import Encoder
    except ImportError:
        _encode = False
    else:
        _encode = Encoder().encode
    return _encode


def number_line(row):
    """The numbers of ``row`` (``float``, ``int``, ``bool``) as their ``repr`` joined by commas.

    By msgspec's encoder when it is installed and its text is ``repr``'s (see the module's
    docstring), else by ``repr``; the text is the same.

    Parameters
    ----------
    row : sequence
        Python numbers.
    """
    encode = _encode if _encode is not None else _encoder()
    if encode:
        try:
            text = encode(row)
        except (TypeError, OverflowError, ValueError):   # not plain numbers: repr decides
            return _DELIMITER.join(map(repr, row))
        if not (text.translate(None, _PLAIN) or _SMALL in text):
            return text[1:-1].decode()
    return _DELIMITER.join(map(repr, row))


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
        types) and never needs quoting, so the line is :func:`number_line` (the values'
        ``repr`` joined by the csv dialect's delimiter) ended by its line terminator, written
        without the csv module's per-field checks (the recorder's row at every step).

        Parameters
        ----------
        row : sequence
            One number per column.
        """
        self._file.write(number_line(row) + _TERMINATOR)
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
