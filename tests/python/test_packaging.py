"""The package as users install it: no links, every subpackage declared, a wheel that runs.

``uavarm.host``, ``uavarm.sim``, ``uavarm.protocol`` and ``uavarm.configs`` are the folders
``host/``, ``sim/``, ``protocol/`` and ``configs/``, mapped by pyproject.toml's
``package-dir``; an ordinary wheel must carry them and run without the checkout's help.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
NATIVE = REPO / ".pio" / "build" / "native" / "program"


def _setuptools_table() -> dict[str, object]:
    data = tomllib.loads((REPO / "pyproject.toml").read_text())
    table: dict[str, object] = data["tool"]["setuptools"]
    return table


def test_no_symbolic_link_is_tracked() -> None:
    listed = subprocess.run(["git", "ls-files", "-s"], cwd=REPO, capture_output=True,
                            text=True, check=True).stdout.splitlines()  # fmt: skip
    links = [line.split("\t", 1)[1] for line in listed if line.startswith("120000")]
    assert links == []


def test_every_subpackage_is_declared() -> None:
    table = _setuptools_table()
    package_dir = table["package-dir"]
    assert isinstance(package_dir, dict)
    found = set()
    for name, folder in package_dir.items():
        base = REPO / folder
        for init in base.rglob("__init__.py"):
            found.add(".".join((name, *init.parent.relative_to(base).parts)))
    assert set(table["packages"]) == found  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel of the project installed into a fresh venv; returns its bin directory.

    The venv sees the project's installed dependencies (a .pth to this interpreter's
    site-packages, whose own .pth files, the editable install's among them, stay unread),
    but uavarm only from the wheel.
    """
    tmp = tmp_path_factory.mktemp("wheel")
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation",
         "-w", str(tmp / "dist"), "-q"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr
    (wheel,) = (tmp / "dist").glob("uavarm-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    ask = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    purelib = Path(subprocess.run([str(venv / "bin" / "python"), "-c", ask],
                                  capture_output=True, text=True, check=True).stdout.strip())
    (purelib / "uavarm_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    put = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install",
         "--no-deps", "--no-index", "-q", str(wheel)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert put.returncode == 0, put.stderr
    return venv / "bin"


def _run(bin_dir: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("UAVARM_ROOT", "PYTHONPATH")}
    return subprocess.run([str(bin_dir / "uavarm"), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300, env=env)  # fmt: skip


def test_the_wheel_holds_the_mapped_packages(installed: Path, tmp_path: Path) -> None:
    shown = subprocess.run(
        [str(installed / "python"), "-c",
         "import uavarm.host.daemon.loop as a, uavarm.sim.flight.world as b,"
         " uavarm.protocol.messages as c, uavarm.paths as p;"
         " print(a.__file__, b.__file__, c.__file__,"
         " p.configs_dir() / 'thesis_x_swing.toml', p.checkout_root())"],
        cwd=tmp_path, capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    site = str(installed.parent / "lib")
    assert all(path.startswith(site) for path in shown[:4]), shown
    assert Path(shown[3]).is_file()
    assert shown[4] == "None"  # outside a checkout, the wheel knows none


def test_the_wheel_runs_help_and_the_arm_model(installed: Path, tmp_path: Path) -> None:
    helped = _run(installed, "--help", cwd=tmp_path)
    assert helped.returncode == 0 and "daemon" in helped.stdout
    fk = _run(installed, "arm", "fk", "--theta", "0", "3", "--json", cwd=tmp_path)
    assert fk.returncode == 0 and '"point_m"' in fk.stdout, fk.stderr


@pytest.mark.skipif(not NATIVE.is_file(), reason="native firmware not built (make native)")
def test_the_wheel_runs_the_sil_loopback_from_a_checkout(installed: Path) -> None:
    # The native firmware is built in a checkout: the installed tool finds it there.
    looped = _run(installed, "loopback", "--sil", "--count", "200", "--json", cwd=REPO)
    assert looped.returncode == 0, looped.stderr


def test_outside_a_checkout_the_sil_loopback_says_what_it_needs(
    installed: Path, tmp_path: Path
) -> None:
    looped = _run(installed, "loopback", "--sil", "--count", "10", cwd=tmp_path)
    assert looped.returncode != 0 and "Traceback" not in looped.stderr
    assert "checkout" in looped.stderr, looped.stderr
