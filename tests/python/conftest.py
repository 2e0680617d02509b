"""Shared pytest set-up.

Tests assert behaviour, never speed (speed is `uavarm bench`'s job): hypothesis's per-example
deadline is off, so a loaded 2-core CI machine cannot fail a correct property.
"""

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "uavarm", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("uavarm")


@pytest.fixture(autouse=True)
def _private_runtime_dir(tmp_path_factory: pytest.TempPathFactory,
                         monkeypatch: pytest.MonkeyPatch) -> None:
    """Give every test its own daemon control-socket directory.

    A daemon started without ``--config`` listens on the default control socket under
    ``$RUNTIME_DIRECTORY``; two tests (or two pytest runs) sharing one would refuse each
    other's daemons (exit 2).
    """
    runtime = tmp_path_factory.mktemp("runtime")
    runtime.chmod(0o700)
    monkeypatch.setenv("RUNTIME_DIRECTORY", str(runtime))
