"""The recorder's row text: msgspec's encoder where its text is ``repr``'s, ``repr`` elsewhere,
the same text either way (mamr_cosim/record.py)."""

import math
import random
import struct

import pytest

from mamr_cosim import record
from mamr_cosim.record import number_line


def _repr_line(row):
    return ",".join(map(repr, row))


def _any_double(rnd):
    """A double of any bit pattern (subnormals, huge, nan and inf included)."""
    return struct.unpack("<d", struct.pack("<Q", rnd.getrandbits(64)))[0]


EDGES = [0.0, -0.0, 1.0, -1.0, 0.1, 0.1 + 0.2, 1e-4, -1e-4, 1e-5, 9.999999999999999e-05,
         0.00010000000000000002, 1e15, 1e16, 9999999999999998.0, 1e16 - 2.0, 1.5e16, 1e22, 5e-324,
         2.2250738585072014e-308,
         1.7976931348623157e308, math.pi, -math.e, 4.99, 123456789012345.6, math.nan, math.inf, -math.inf,
         0, 1, -7, 2 ** 63, 2 ** 64 + 1, -(2 ** 70), True, False]


def test_edge_values_alone_and_in_rows_read_as_repr():
    for x in EDGES:
        assert number_line([x]) == repr(x)
        assert number_line([1.5, x, -2]) == _repr_line([1.5, x, -2])
    assert number_line(EDGES) == _repr_line(EDGES)
    assert number_line([]) == ""


@pytest.mark.parametrize("band", [(-1.0, 1.0), (-100.0, 100.0), (-1e-3, 1e-3), (-1e-4, 1e-4), (9e15, 2e16)])
def test_random_rows_read_as_repr(band):
    rnd = random.Random(hash(band) & 0xFFFF)
    for _ in range(20000):
        row = [rnd.uniform(*band) for _ in range(11)] + [rnd.randint(0, 3), _any_double(rnd)]
        assert number_line(row) == _repr_line(row)


def test_random_doubles_of_every_magnitude_read_as_repr():
    rnd = random.Random(7)
    for _ in range(100000):
        x = rnd.uniform(-1.0, 1.0) * 10.0 ** rnd.randint(-12, 20)
        assert number_line([x]) == repr(x)


def test_the_fast_path_is_msgspec_and_gives_the_same_text():
    pytest.importorskip("msgspec")
    assert record._encoder()                    # installed: rows go through it
    row = [4.99, 5.185362738648464, 0, 1, -0.000438229933752996, -1.0, 1.6674356576646887]
    assert record._encode(row) == ("[" + _repr_line(row) + "]").encode()
    assert number_line(row) == _repr_line(row)


def test_without_msgspec_the_text_is_repr(monkeypatch):
    monkeypatch.setattr(record, "_encode", False)
    row = [1e-5, 0.25, 3, True]
    assert number_line(row) == "1e-05,0.25,3,True"
