"""Where uavarm finds its files: its packages' sources, the shipped scenarios, a checkout.

The import packages ``uavarm.host``, ``uavarm.sim`` and ``uavarm.protocol`` are the top-level
folders ``host/``, ``sim/`` and ``protocol/`` of the repository, mapped by setuptools'
``package-dir`` (pyproject.toml); ``uavarm.configs`` is ``configs/`` (the scenario files,
shipped as package data). Code asks this module for a location instead of counting parent
directories from ``__file__``, so it runs the same from a checkout (editable install) and
from an installed wheel.

Some things exist only in a checkout: the native firmware build, the qemu budget program,
the benchmarks, the run cache. :func:`checkout_root` finds one: ``$UAVARM_ROOT``, else the
source tree this package was installed from in editable mode, else the working directory
when it is a checkout.
"""

from __future__ import annotations

import importlib
import os
from importlib import resources
from pathlib import Path

import uavarm

# A directory is a uavarm checkout when it holds these.
_CHECKOUT_MARKERS = ("platformio.ini", "protocol/schema.toml", "firmware")


class CheckoutMissing(FileNotFoundError):
    """A uavarm checkout is needed (native firmware, benchmarks) and none was found."""


def package_dir(name: str = "") -> Path:
    """Directory of the sources of ``uavarm.<name>`` (``host``, ``sim``...; "": uavarm)."""
    module = importlib.import_module(f"uavarm.{name}" if name else "uavarm")
    paths = list(getattr(module, "__path__", []))
    if not paths:
        raise ValueError(f"uavarm.{name} is not a package")
    return Path(paths[0]).resolve()


def configs_dir() -> Path:
    """Return the shipped scenario files' directory (``configs/`` of the repository)."""
    return Path(str(resources.files("uavarm.configs")))


def _is_checkout(path: Path) -> bool:
    return all((path / marker).exists() for marker in _CHECKOUT_MARKERS)


def checkout_root() -> Path | None:
    """Return the uavarm checkout in use, or None (an installed wheel run elsewhere)."""
    override = os.environ.get("UAVARM_ROOT")
    if override:
        return Path(override).resolve()
    source = Path(uavarm.__file__).resolve().parent.parent
    if _is_checkout(source):
        return source
    cwd = Path.cwd()
    return cwd if _is_checkout(cwd) else None


def require_checkout(what: str) -> Path:
    """Return the checkout, or raise :class:`CheckoutMissing` saying that ``what`` needs one.

    Raises
    ------
    CheckoutMissing
        When no checkout is found.
    """
    root = checkout_root()
    if root is None:
        raise CheckoutMissing(
            f"{what} needs a uavarm checkout (run from one, or set UAVARM_ROOT to it)"
        )
    return root


def work_dir() -> Path:
    """Where generated outputs go by default: the checkout, else the working directory."""
    return checkout_root() or Path.cwd()


def native_program() -> Path:
    """Return the native firmware executable (``$UAVARM_NATIVE_FIRMWARE`` overrides).

    Raises
    ------
    FileNotFoundError
        When it has not been built.
    CheckoutMissing
        When no override is set and no checkout is found.
    """
    override = os.environ.get("UAVARM_NATIVE_FIRMWARE")
    path = (
        Path(override)
        if override
        else require_checkout("the native firmware") / ".pio" / "build" / "native" / "program"
    )
    if not path.is_file():
        raise FileNotFoundError(
            f"native firmware not built: {path} (run `make native` or `pio run -e native`)"
        )
    return path
