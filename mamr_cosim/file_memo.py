"""What is computed from files, remembered in this process for as long as the files stay as they are.

Every run names the code it came from (the model hash, the FMU folder's key, the compiled set's
key); reading and hashing the same thirty-odd files each time cost milliseconds per run.  The
standard library only.
"""

from pathlib import Path

_REMEMBERED = {}


def remembered(files, compute, *extra):
    """``compute(files, *extra)``, computed once per state of ``files`` and value of ``extra``.

    A file's state is its name, modification time in nanoseconds, size and inode: an edit, a
    rename or a replacement computes afresh.

    Parameters
    ----------
    files : iterable of path
        The files the value is computed from, in a fixed order.
    compute : callable
        Takes the list of :class:`~pathlib.Path` (and ``extra``) and returns the value.
    extra : hashable
        Further arguments of ``compute``, part of the key.
    """
    files = [Path(f) for f in files]
    key = (compute, extra, tuple((str(f), st.st_mtime_ns, st.st_size, st.st_ino)
                                 for f in files for st in (f.stat(),)))
    if key not in _REMEMBERED:
        _REMEMBERED[key] = compute(files, *extra)
    return _REMEMBERED[key]
