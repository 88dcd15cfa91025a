"""The project installs as a wheel and runs from anywhere: nothing reaches back into the checkout.

The wheel is built from a copy of the checkout and installed into a fresh virtual environment without its
dependencies; those are the test environment's own (a ``.pth`` line to its site-packages, and the library
path the ROS wheels' bootstrapper would set), so the test needs no network and no second 700 MB install.
What it checks is the project's own wheel: its modules, its package data (the shipped configs) and that every
command finds them from a directory outside the checkout.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("install")]  # one worker builds and installs once
TOP_LEVEL_SKIP = {".venv", ".git", "out", "bags", "build", "dist", ".pytest_cache", ".hypothesis"}


def _skip(folder, names):
    """What the copy of the checkout leaves out: caches everywhere, the top level's runs, venv and bags."""
    top = Path(folder) == REPO
    return {n for n in names if n == "__pycache__" or n.endswith(".egg-info") or (top and n in TOP_LEVEL_SKIP)}


def _run(argv, cwd, env=None, timeout=300):
    r = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    return r.returncode, r.stdout, r.stderr


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python of a fresh venv holding only the project's wheel, its environment, a folder outside the checkout)."""
    tmp = tmp_path_factory.mktemp("install")
    src = tmp / "src"
    shutil.copytree(REPO, src, ignore=_skip)
    rc, out, err = _run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp / "dist"), str(src)], cwd=tmp
    )
    assert rc == 0, err[-2000:]
    wheel = next((tmp / "dist").glob("*.whl"))
    rc, out, err = _run([sys.executable, "-m", "venv", str(tmp / "venv")], cwd=tmp)
    assert rc == 0, err
    python = tmp / "venv" / "bin" / "python"
    rc, out, err = _run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], cwd=tmp)
    assert rc == 0, err[-2000:]
    ours = Path(sysconfig.get_paths()["purelib"])
    site = Path(
        subprocess.check_output(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True
        ).strip()
    )
    (site / "_test_dependencies.pth").write_text(f"{ours}\n")
    libs = [str(p) for p in sorted(ours.glob("ros_*.libs"))] + [str(Path(sys.prefix) / "lib")]
    env = dict(
        os.environ,
        _ROS_WHEELS_BOOTSTRAP_COMPLETE="1",
        LD_LIBRARY_PATH=os.pathsep.join(libs + [os.environ.get("LD_LIBRARY_PATH", "")]),
    )
    env.pop("PYTHONPATH", None)
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return python, env, elsewhere, wheel


def test_the_wheel_carries_the_shipped_configs_and_vehicle_classes_as_package_data(installed):
    _, _, _, wheel = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in sorted((REPO / "config").iterdir()):
        if f.suffix in (".yaml", ".json"):
            assert f"auv_sim/config/{f.name}" in names, f"{f.name} missing from the wheel"
    for f in sorted((REPO / "auv_formation" / "vehicles").glob("*.yaml")):
        assert f"auv_formation/vehicles/{f.name}" in names, f"{f.name} missing from the wheel"


def test_the_installed_study_passes_from_a_directory_outside_the_checkout(installed):
    python, env, elsewhere, _ = installed
    rc, out, err = _run([str(python), "-m", "auv_sim.study"], cwd=elsewhere, env=env)
    assert rc == 0, err[-2000:] + out[-2000:]
    assert "specification: PASSED" in out
    assert str(REPO) not in err, "the installed study read the checkout's files"
    assert "site-packages/auv_sim/config/seabed_scan.yaml" in err  # the config it names as it starts
    assert (elsewhere / "out" / "seabed_scan-latest" / "metrics.json").exists()
    # A shipped config by its name, as the README writes it, from anywhere; a missing one is one line.
    rc, out, err = _run(
        [
            str(python),
            "-m",
            "auv_sim.suite",
            "--rows",
            "paper-now",
            "--seeds",
            "1",
            "--base",
            "config/seabed_scan_noisy.yaml",
        ],
        cwd=elsewhere,
        env=env,
    )
    assert rc == 0, err[-2000:] + out[-2000:]
    rc, out, err = _run([str(python), "-m", "auv_sim.study", "--config", "nowhere.yaml"], cwd=elsewhere, env=env)
    assert rc == 2 and err.count("\n") == 1 and "nowhere.yaml: no such config file" in err, err


@pytest.mark.ros
def test_the_installed_bringup_flies_from_a_directory_outside_the_checkout(installed):
    python, env, elsewhere, _ = installed
    rc, out, err = _run(
        [
            str(python),
            "-m",
            "auv_sim.bringup",
            "--duration",
            "3",
            "--no-bag",
            "--no-figures",
            "--out",
            str(elsewhere / "ros"),
        ],
        cwd=elsewhere,
        env=env,
    )
    assert "Traceback" not in err, err[-3000:]
    assert (elsewhere / "ros" / "metrics.json").exists(), err[-2000:] + out[-2000:]
    assert "[pass] distance funnels" in out and "[pass] collision-free" in out, out


def test_every_package_of_the_tree_is_in_the_wheel_list():
    import tomllib

    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(REPO).parts)
        for top in ("auv_formation", "auv_sim")
        for p in (REPO / top).rglob("__init__.py")
    } | {"auv_sim.config"}
    assert listed == found, f"pyproject.toml [tool.setuptools] packages: add {found - listed}, drop {listed - found}"
