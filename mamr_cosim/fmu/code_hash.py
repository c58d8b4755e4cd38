"""A hash of Python code that changes only when the code could compute something else.

:func:`code_digest` hashes each file's syntax tree, not its bytes: comments, docstrings
(and any other statement that is a bare string), blank lines, line breaks, spacing and
quoting drop out, so a reworded docstring or a reformatted line keeps the digest, while any
change of a name, a constant, an operator or a statement changes it.  The tree is written
out by :func:`canonical` (node type, then each field that is set) rather than by
:func:`ast.dump`, whose output differs between Python versions (3.13 leaves out empty
fields); fields that are None or empty are left out here, so a field a newer Python adds
(e.g. ``type_params``, 3.12) leaves the digest of code that does not use it unchanged.
"""

import ast
import hashlib
from pathlib import Path

from ..file_memo import remembered


def _is_bare_string(node):
    return (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str))


def canonical(node):
    """The code's syntax tree as text, without positions, comments or bare-string statements.

    Parameters
    ----------
    node : ast.AST, list or constant
        A syntax tree (``ast.parse(source)``) or one of its field values.

    Returns
    -------
    str
    """
    if isinstance(node, ast.AST):
        parts = []
        for name, value in ast.iter_fields(node):
            if name in ("type_comment", "kind"):      # comments and the u'' prefix: no effect
                continue
            if isinstance(value, list):
                value = [v for v in value if not _is_bare_string(v)]
            if value is None or value == []:
                continue
            parts.append(f"{name}={canonical(value)}")
        return f"{type(node).__name__}({','.join(parts)})"
    if isinstance(node, list):
        return "[" + ",".join(canonical(v) for v in node) + "]"
    return repr(node)


def code_digest(files):
    """SHA-256 (hex) of the syntax trees of Python files, each under its file name.

    Parameters
    ----------
    files : iterable of Path
        The ``.py`` files, in a fixed order.

    Returns
    -------
    str
        64 hex digits.

    Raises
    ------
    SyntaxError
        When a file is not valid Python.
    """
    return remembered(files, _digest)       # every run names the model hash


def _digest(files):
    h = hashlib.sha256()
    for f in files:
        source = Path(f).read_bytes()
        h.update(Path(f).name.encode() + b"\0")
        h.update(_tree_digest(hashlib.sha256(source).digest(), source, str(f)) + b"\0")
    return h.hexdigest()


_TREES = {}


def _tree_digest(key, source, filename):
    """SHA-256 of one source's canonical tree, remembered by the SHA-256 of its bytes
    (every in-process run names the model hash: parsing ~60 files each time cost 0.2 s)."""
    if key not in _TREES:
        tree = ast.parse(source, filename=filename)
        _TREES[key] = hashlib.sha256(canonical(tree).encode()).digest()
    return _TREES[key]
