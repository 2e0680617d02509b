"""The exit codes of every ``uavarm`` command (docs/cli.md).

A leaf module: the daemon and the simulator return these without importing the CLI's helpers.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_FAILED = 1  # the operation ran and failed: a run failed, the link did not come up
EXIT_USAGE = 2  # usage or input error: bad flag value, unreadable input, unwritable output
EXIT_UNAVAILABLE = 3  # a part is not available here
EXIT_REFUSED = 4  # daemon, monitor: refused to operate (the firmware speaks another schema)
