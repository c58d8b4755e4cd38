"""``mamr-cosim verify``: the committed references pass, a changed gain fails readably, --update fixes it."""

import csv
import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from mamr_cosim.cli import main
from mamr_cosim.scenarios import SCENARIOS
from mamr_cosim.verify import HEADING_TOL_DEG, POSITION_TOL, compare, read_manifest

REFERENCE = Path(__file__).parent / "reference"
RUNS = [r.name for s in SCENARIOS.values() for r in s.runs]


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir())}


def _junit(path):
    suite = ET.parse(path).getroot().find("testsuite")
    cases = {tc.get("name"): tc for tc in suite.findall("testcase")}
    return suite, cases


def _rows(out):
    """Table rows of the verify output, by run name: the cells split on runs of spaces."""
    rows = {}
    for line in out.splitlines():
        cells = line.split()
        if len(cells) == 9 and cells[1] in RUNS:
            rows[cells[1]] = cells
    return rows


def test_committed_references_pass(fmu_dir, tmp_path, capsys):
    before = _snapshot(REFERENCE)
    junit = tmp_path / "verify.xml"
    args = ["verify", "--reference", str(REFERENCE), "--fmu-dir", str(fmu_dir), "--junit", str(junit)]
    assert main(args) == 0
    out = capsys.readouterr().out
    rows = _rows(out)
    assert sorted(rows) == sorted(RUNS) and all(r[-1] == "pass" for r in rows.values())
    assert f"{len(RUNS)} passed, 0 failed" in out
    assert all(float(r[2]) <= 1000 * POSITION_TOL and float(r[3]) <= HEADING_TOL_DEG for r in rows.values())
    suite, cases = _junit(junit)
    assert suite.get("tests") == str(len(RUNS)) and suite.get("failures") == "0"
    assert sorted(cases) == sorted(RUNS) and not any(tc.find("failure") is not None for tc in cases.values())
    assert _snapshot(REFERENCE) == before
    manifest = read_manifest(REFERENCE)
    assert sorted(manifest["runs"]) == sorted(RUNS)
    assert all((REFERENCE / e["csv"]).stat().st_size < 30_000 for e in manifest["runs"].values())


def test_changed_gain_fails_then_update_passes(fmu_dir, tmp_path, capsys):
    ref = tmp_path / "reference"
    shutil.copytree(REFERENCE, ref)
    committed = _snapshot(REFERENCE)
    args = ["verify", "--reference", str(ref), "--fmu-dir", str(fmu_dir), "--set", "controller.Kp=20"]
    junit = tmp_path / "fail.xml"

    assert main(args + ["--junit", str(junit)]) == 1
    out = capsys.readouterr().out
    print(out)
    rows = _rows(out)
    assert sorted(rows) == sorted(RUNS)
    failing = [name for name, r in rows.items() if r[-1] == "FAIL"]
    assert failing, out
    for name in failing:
        assert float(rows[name][2]) > 1000 * POSITION_TOL or float(rows[name][3]) > HEADING_TOL_DEG
        assert any(line.startswith(f"FAIL {name}: ") and "tolerance" in line for line in out.splitlines())
    assert f"{len(RUNS) - len(failing)} passed, {len(failing)} failed" in out
    assert 'parameters differ from the references\': {"plant": {}, "controller": {"Kp": 20.0}}' in out
    suite, cases = _junit(junit)
    assert suite.get("failures") == str(len(failing))
    assert {n for n, tc in cases.items() if tc.find("failure") is not None} == set(failing)
    assert "position deviates by" in cases[failing[0]].find("failure").get("message")

    assert main(args + ["--update"]) == 0
    out = capsys.readouterr().out
    assert ('manifest: parameters {"plant": {}, "controller": {}} -> '
            '{"plant": {}, "controller": {"Kp": 20.0}}') in out
    changed = [line.strip() for line in out.splitlines() if ": CHANGED: max deviation" in line]
    assert sorted(line.split(":")[0] for line in changed) == sorted(failing), out
    assert read_manifest(ref)["parameters"]["controller"] == {"Kp": 20.0}

    assert main(args) == 0
    out = capsys.readouterr().out
    assert f"{len(RUNS)} passed, 0 failed" in out and "FAIL" not in out
    assert main(["verify", "--reference", str(ref), "--fmu-dir", str(fmu_dir)]) == 1   # default Kp fails now
    capsys.readouterr()
    assert _snapshot(REFERENCE) == committed


def test_a_corrupted_reference_fails_only_its_run(fmu_dir, tmp_path, capsys):
    ref = tmp_path / "reference"
    shutil.copytree(REFERENCE, ref)
    path = ref / "exp3.csv"
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    k = len(rows) // 2
    rows[k][2] = repr(float(rows[k][2]) + 3 * POSITION_TOL)        # one y sample moved by 6 mm
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    assert main(["verify", "--reference", str(ref), "--fmu-dir", str(fmu_dir)]) == 1
    table = _rows(capsys.readouterr().out)
    assert [n for n, r in table.items() if r[-1] == "FAIL"] == ["exp3"]
    assert float(table["exp3"][2]) == pytest.approx(1000 * 3 * POSITION_TOL, abs=1e-3)


@pytest.mark.slow  # a second full update; test_changed_gain_fails_then_update_passes stays
def test_update_reports_new_and_removed(fmu_dir, tmp_path, capsys):
    ref = tmp_path / "reference"
    shutil.copytree(REFERENCE, ref)
    manifest = (ref / "manifest.json").read_text()
    (ref / "manifest.json").write_text(manifest.replace('"exp5"', '"exp0"').replace("exp5.csv", "exp0.csv"))
    (ref / "exp5.csv").rename(ref / "exp0.csv")
    assert main(["verify", "--reference", str(ref), "--fmu-dir", str(fmu_dir)]) == 1
    out = capsys.readouterr().out
    assert "FAIL exp5: no reference" in out and "references without a scenario: exp0" in out
    assert main(["verify", "--reference", str(ref), "--fmu-dir", str(fmu_dir), "--update"]) == 0
    out = capsys.readouterr().out
    assert "exp5: new reference" in out and "exp0: removed" in out and "exp1: unchanged" in out
    assert not (ref / "exp0.csv").exists()
    assert (ref / "exp5.csv").read_bytes() == (REFERENCE / "exp5.csv").read_bytes()


def test_missing_references_is_a_user_error(fmu_dir, tmp_path, capsys):
    assert main(["verify", "--reference", str(tmp_path / "none"), "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no references in" in err and "--update" in err
    assert main(["verify", "--reference", str(REFERENCE), "--fmu-dir", str(fmu_dir),
                 "--set", "controller.Kq=1"]) == 2
    assert "no parameter named 'Kq'" in capsys.readouterr().err


def _traj(t, x, y, theta):
    return {"time": np.asarray(t, float), "plant.x": np.asarray(x, float), "plant.y": np.asarray(y, float),
            "plant.theta": np.asarray(theta, float)}


def test_compare_closed_forms():
    t = np.arange(0, 2.001, 0.01)
    ref = _traj(t, t, 0 * t, 0 * t)
    assert compare(ref, ref) == (0.0, 0.0)
    moved = _traj(t, t + 0.003, 0 * t + 0.004, 0 * t + math.radians(0.25))
    dpos, dhead = compare(ref, moved)
    assert dpos == pytest.approx(0.005) and dhead == pytest.approx(0.25)
    # headings either side of +-180 deg are 2 degrees apart, not 358
    a = _traj(t, t, 0 * t, 0 * t + math.pi - math.radians(1))
    b = _traj(t, t, 0 * t, 0 * t - math.pi + math.radians(1))
    assert compare(a, b)[1] == pytest.approx(2.0)
    # a run that stops early is held at its last pose: compared with where the reference goes on to
    short = _traj(t[:101], t[:101], 0 * t[:101], 0 * t[:101])
    assert compare(ref, short)[0] == pytest.approx(1.0)
    assert compare(short, ref)[0] == pytest.approx(1.0)
    # a decimated reference is not interpolated between its samples
    curve = _traj(t, np.sin(3 * t), np.cos(3 * t), 3 * t)
    coarse = {k: v[::10] for k, v in curve.items()}
    assert compare(coarse, curve) == (0.0, 0.0)
