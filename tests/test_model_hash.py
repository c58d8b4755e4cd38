"""The model hash names the model's code, not its comments, docstrings or layout."""

import json
import shutil
from pathlib import Path

from mamr_cosim.fmu.build import hashed_files, model_dir, model_hash, source_files
from mamr_cosim.fmu.code_hash import canonical, code_digest
from mamr_cosim.verify import MANIFEST

ROOT = Path(__file__).resolve().parent.parent

BASE = '''"""Module docstring."""

def f(x, k=2.0):
    """Twice x."""
    return k * x  # scaled
'''

SAME = [  # the same code: other docstrings, comments, spacing, quotes, line breaks
    BASE.replace('"""Twice x."""', '"""Twice x, reworded\n\n    at length."""'),
    BASE.replace("  # scaled", ""),
    BASE.replace('"""Module docstring."""\n', ""),
    '\n\ndef f(x,\n      k = 2.0):\n    return (k *\n            x)\n',
    BASE.replace("    return k * x", "    'a bare string statement'\n    return k * x"),
]

OTHER = [  # different code: a constant, an operator, a name, a statement
    BASE.replace("k=2.0", "k=2.5"),
    BASE.replace("k * x", "k + x"),
    BASE.replace("k * x", "x * k"),
    BASE.replace("def f", "def g"),
    BASE.replace("    return k * x", "    x = abs(x)\n    return k * x"),
    BASE.replace('"""Twice x."""', 'label = "Twice x."'),   # a string that is assigned is code
]


def _digest(tmp_path, text):
    path = tmp_path / "m.py"
    path.write_text(text)
    return code_digest([path])


def test_digest_ignores_comments_docstrings_and_layout(tmp_path):
    base = _digest(tmp_path, BASE)
    assert len(base) == 64
    assert [_digest(tmp_path, s) for s in SAME] == [base] * len(SAME)


def test_digest_changes_with_the_code(tmp_path):
    base = _digest(tmp_path, BASE)
    digests = [_digest(tmp_path, s) for s in OTHER]
    assert base not in digests and len(set(digests)) == len(OTHER)


def test_digest_depends_on_file_names(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text(BASE)
    b.write_text(BASE)
    assert code_digest([a]) != code_digest([b])
    assert code_digest([a, b]) != code_digest([b, a])


def test_canonical_has_no_positions():
    import ast

    text = canonical(ast.parse("x = 1\n"))
    assert text == "Module(body=[Assign(targets=[Name(id='x',ctx=Store())],value=Constant(value=1))])"


def test_model_hash_ignores_a_docstring_edit_but_not_a_code_edit(tmp_path):
    variant = tmp_path / "model"
    shutil.copytree(model_dir(), variant, ignore=shutil.ignore_patterns("__pycache__"))
    plant = variant / "plant.py"
    code = plant.read_text()
    plant.write_text(code.replace('"""', '"""Reworded. ', 1) + "\n# a comment\n")
    assert model_hash(variant) == model_hash()
    plant.write_text(code.replace("F = motor_force(", "F = 0.5 * motor_force(", 1))
    assert model_hash(variant) != model_hash()


def test_build_script_and_shim_are_staleness_sources_but_not_hashed():
    names = {f.name for f in source_files()}
    hashed = {f.name for f in hashed_files()}
    assert {"build.py", "code_hash.py", "fmi2_error_shim.c"} <= names - hashed
    assert {"plant.py", "controller.py", "slave_base.py", "mamr_plant.py"} <= hashed


def test_reference_manifest_names_the_current_model():
    """Else every ``verify`` notes 'model code changed'; a model change that keeps the
    nine runs is recorded with ``mamr-cosim verify --update`` (the trajectories stay)."""
    manifest = json.loads((ROOT / "tests" / "reference" / MANIFEST).read_text())
    assert manifest["model_hash"] == model_hash(), (
        "tests/reference/manifest.json names another model: run 'mamr-cosim verify' and, "
        "if the runs are unchanged, 'mamr-cosim verify --update'")

