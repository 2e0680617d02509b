#!/usr/bin/env python3
"""Make PlatformIO work offline for this project (called by ``make setup``).

PlatformIO normally downloads its SCons ("tool-scons") and the platform's toolchains from
its registry, which these machines cannot reach. We register a tool-scons package built
from PyPI's scons (already in the venv) inside the project's PlatformIO core dir
(``.platformio``, set in platformio.ini) and turn off telemetry and update checks. The
platform is the local ``tools/pio/platform`` (``symlink://`` in platformio.ini, linked by the
first ``pio run``; it uses Debian's toolchains and names no packages), so ``pio run`` never
needs the network. platformio and scons themselves are pinned in requirements/lock.txt.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORE_DIR = ROOT / ".platformio"


def pio_required_scons() -> str:
    """Return the tool-scons requirement of the installed PlatformIO (e.g. "~4.41101.0")."""
    from platformio.dependencies import get_core_dependencies

    return str(get_core_dependencies()["tool-scons"])


def scons_release(tool_version: str) -> str | None:
    """Return the SCons release a tool-scons version packages ("4.41101.0" -> "4.11.1")."""
    parts = tool_version.split(".")
    if len(parts) < 2 or len(parts[1]) != 5 or not parts[1].isdigit():
        return None
    return f"{parts[0]}.{int(parts[1][1:3])}.{int(parts[1][3:5])}"


def register_tool_scons() -> None:
    """Create ``.platformio/packages/tool-scons`` that runs the venv's SCons."""
    import SCons

    requirement = pio_required_scons()
    version = requirement.lstrip("~^=<> ")
    wanted = scons_release(version)
    if wanted and wanted != SCons.__version__:
        print(f"note: PlatformIO expects SCons {wanted} (tool-scons {requirement}); "
              f"the venv has {SCons.__version__} (requirements/lock.txt pins both)")
    pkg = CORE_DIR / "packages" / "tool-scons"
    manifest = {
        "name": "tool-scons",
        "version": version,
        "description": f"SCons {SCons.__version__} from PyPI, registered offline by uavarm",
        "keywords": ["build tool"],
        "system": "*",
    }
    piopm = {
        "type": "tool",
        "name": "tool-scons",
        "version": version,
        "spec": {"owner": "platformio", "id": None, "name": "tool-scons", "requirements": None,
                 "uri": None},
    }
    current = pkg / "package.json"
    if current.is_file() and json.loads(current.read_text()) == manifest:
        return
    if pkg.exists():
        shutil.rmtree(pkg)
    pkg.mkdir(parents=True)
    (pkg / "package.json").write_text(json.dumps(manifest, indent=2) + "\n")
    (pkg / ".piopm").write_text(json.dumps(piopm) + "\n")
    (pkg / ".piokeep").write_text("")  # keep PlatformIO from pruning it as 'unnecessary'
    (pkg / "scons.py").write_text(
        "# Runs the SCons that pip installed next to PlatformIO.\n"
        "import sys\n\nfrom SCons.Script import main\n\nsys.exit(main())\n"
    )
    print(f"registered tool-scons {version} (SCons {SCons.__version__}) in {pkg}")


def pio(*args: str) -> None:
    """Run the venv's ``pio`` with the project's core dir and no network chatter."""
    exe = Path(sys.executable).with_name("pio")
    env = dict(os.environ, PLATFORMIO_CORE_DIR=str(CORE_DIR))
    subprocess.run([str(exe), *args], check=True, cwd=ROOT, env=env,
                   stdout=subprocess.DEVNULL)


def main() -> int:
    """Register tool-scons, silence telemetry and update checks."""
    CORE_DIR.mkdir(exist_ok=True)
    register_tool_scons()
    pio("settings", "set", "enable_telemetry", "No")
    pio("settings", "set", "check_platformio_interval", "3650")
    pio("settings", "set", "check_prune_system_threshold", "0")
    return 0


if __name__ == "__main__":
    sys.exit(main())
