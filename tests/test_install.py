"""A normal (non-editable) install works: the wheel holds every package, and the installed
command runs a manoeuvre from an empty directory, with no checkout on the path."""

import json
import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                    "-w", str(out), str(ROOT)], check=True, capture_output=True, timeout=300)
    return next(out.glob("mamr_cosim-*.whl"))


def test_the_wheel_holds_every_package(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    packages = {p.parent.relative_to(ROOT).as_posix() for p in (ROOT / "mamr_cosim").rglob("__init__.py")}
    held = {str(Path(n).parent.as_posix()) for n in names if n.endswith("__init__.py")}
    assert packages <= held, f"missing from the wheel: {sorted(packages - held)}"
    assert "fmu_src/fmi2_error_shim.c" in names and "fmu_src/mamr_plant.py" in names


def test_the_installed_command_parks_from_an_empty_directory(wheel, tmp_path):
    env_dir = tmp_path / "v"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    # the dependencies come from this environment; mamr_cosim only from the wheel
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q",
                    str(wheel)], check=True, capture_output=True, timeout=300)
    work = tmp_path / "empty"
    work.mkdir()
    command = env_dir / "bin" / "mamr-cosim"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MAMR_COSIM_DEBUG")}
    res = subprocess.run([str(command), "run", "--json"], cwd=work, capture_output=True, text=True,
                         timeout=600, env=env)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["parked"] and summary["position_error"] < 0.02
    where = subprocess.run([str(py), "-c", "import mamr_cosim; print(mamr_cosim.__file__)"], cwd=work,
                           capture_output=True, text=True, env=env).stdout
    assert str(ROOT) not in where and str(site) in where
    assert (work / "build" / "fmus" / "MamrPlant.fmu").is_file()
    assert (work / "runs" / "exp1" / "exp1" / "trajectory.csv").is_file()

