"""A normal (non-editable) install works: the wheel holds every package, the firmware sources and the
paper runs' references, and the installed command runs a manoeuvre, verifies against the shipped
references and builds the firmware from an empty directory, with no checkout on the path and nothing
written to that directory but the run's record."""

import json
import os
import select
import shutil
import signal
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = "mamr_cosim/_shipped"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                    "-w", str(out), str(ROOT)], check=True, capture_output=True, timeout=300)
    return next(out.glob("mamr_cosim-*.whl"))


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    """(bin folder, site-packages, environment) of a fresh venv with the wheel and this one's dependencies."""
    env_dir = tmp_path_factory.mktemp("venv") / "v"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    # the dependencies come from this environment; mamr_cosim only from the wheel (--ignore-installed:
    # this environment may hold an editable install, which pip would take as already there, and must
    # not uninstall)
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
                    "--ignore-installed", "-q", str(wheel)], check=True, capture_output=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MAMR_COSIM_DEBUG")}
    env["MAMR_COSIM_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    return env_dir / "bin", site, env


def checkout_files(folder, exclude=()):
    """The files git tracks under ``folder`` of the checkout (relative paths), else every file but
    those under ``exclude``."""
    r = subprocess.run(["git", "-C", str(ROOT), "ls-files", folder], capture_output=True, text=True)
    if r.returncode == 0 and r.stdout.strip():
        return {Path(p).relative_to(folder).as_posix() for p in r.stdout.split()}
    base = ROOT / folder
    return {p.relative_to(base).as_posix() for p in base.rglob("*")
            if p.is_file() and not set(p.relative_to(base).parts) & set(exclude)}


def test_the_wheel_holds_every_package_the_firmware_and_the_references(wheel):
    z = zipfile.ZipFile(wheel)
    names = z.namelist()
    packages = {p.parent.relative_to(ROOT).as_posix() for p in (ROOT / "mamr_cosim").rglob("__init__.py")}
    held = {str(Path(n).parent.as_posix()) for n in names if n.endswith("__init__.py")}
    assert packages <= held, f"missing from the wheel: {sorted(packages - held)}"
    assert "fmu_src/fmi2_error_shim.c" in names and "fmu_src/mamr_plant.py" in names
    firmware = {n[len(f"{SHIPPED}/firmware/"):] for n in names if n.startswith(f"{SHIPPED}/firmware/")}
    assert firmware == checkout_files("firmware", exclude=("build",))
    assert not any("/build/" in n for n in names)
    references = {n[len(f"{SHIPPED}/reference/"):] for n in names if n.startswith(f"{SHIPPED}/reference/")}
    assert references == checkout_files("tests/reference") and "manifest.json" in references
    manifest = (ROOT / "tests" / "reference" / "manifest.json").read_bytes()
    assert z.read(f"{SHIPPED}/reference/manifest.json") == manifest
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "mamr-cosim = mamr_cosim.cli:console_main" in z.read(entry_points).decode()


def test_the_installed_package_finds_its_shipped_data_in_site_packages(installed, tmp_path):
    bindir, site, env = installed
    code = ("import mamr_cosim, mamr_cosim.shipped as s; "
            "from mamr_cosim.hil.pil import firmware_dir, build_dir; print(mamr_cosim.__file__); "
            "print(firmware_dir()); print(s.reference_dir()); print(build_dir())")
    out = subprocess.run([str(bindir / "python"), "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    assert out[:3] == [str(site / "mamr_cosim" / "__init__.py"), str(site / SHIPPED / "firmware"),
                       str(site / SHIPPED / "reference")]
    assert Path(out[3]).parent == Path(env["MAMR_COSIM_CACHE"]) / "firmware"


@pytest.mark.slow  # a wheel install's run and verify; .ci/wheel_check runs every installed command
def test_the_installed_command_parks_and_verifies_from_an_empty_directory(installed, tmp_path):
    bindir, site, env = installed
    work = tmp_path / "empty"
    work.mkdir()
    res = subprocess.run([str(bindir / "mamr-cosim"), "run", "--json"], cwd=work, capture_output=True,
                         text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["parked"] and summary["position_error"] < 0.02
    assert Path(summary["units"]["plant"]["path"]).parent.parent == Path(env["MAMR_COSIM_CACHE"]) / "fmus"
    assert (work / "runs" / "exp1" / "exp1" / "trajectory.csv").is_file()
    ver = subprocess.run([str(bindir / "mamr-cosim"), "verify"], cwd=work, capture_output=True, text=True,
                         timeout=600, env=env)
    assert ver.returncode == 0, ver.stdout + ver.stderr
    assert str(site / SHIPPED / "reference") in ver.stdout and "9 passed, 0 failed" in ver.stdout, ver.stdout
    assert sorted(p.name for p in work.iterdir()) == ["runs"]          # no build/, nothing else


@pytest.mark.skipif(shutil.which("avr-gcc") is None or not Path("/usr/include/simavr/sim_avr.h").exists(),
                    reason="needs gcc-avr, avr-libc, arduino-core-avr and libsimavr-dev")
def test_the_installed_pil_builds_the_shipped_firmware_into_the_cache(installed, tmp_path):
    bindir, site, env = installed
    proc = subprocess.Popen([str(bindir / "mamr-cosim"), "pil", "--fast"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 120)
        assert ready, "pil printed no port path"
        pty = proc.stdout.readline().strip()
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert pty.startswith("/dev/"), err
    assert proc.returncode == 0 and "pin changes" in err, err
    built = list((Path(env["MAMR_COSIM_CACHE"]) / "firmware").glob("*/mamr_hil.elf"))
    assert len(built) == 1 and (built[0].parent / "mamr_pil").is_file()
    assert list(tmp_path.iterdir()) == [] and not (site / SHIPPED / "firmware" / "build").exists()
