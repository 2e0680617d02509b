"""Start and stop the native firmware build (the SIL executable) for a simulated flight."""

from __future__ import annotations

import os
import subprocess
import tempfile
from dataclasses import dataclass

from uavarm.paths import native_program
from uavarm.sim.wholestack.lockstep import LockstepError, LockstepServer

__all__ = ["FirmwareProcess", "native_program"]


@dataclass
class FirmwareProcess:
    """A running native firmware: its process, host-link pty and lockstep connection."""

    process: subprocess.Popen[bytes]
    host_pty: str
    lockstep: LockstepServer | None
    workdir: tempfile.TemporaryDirectory[str]

    @classmethod
    def start(cls, *, lockstep: bool = True, servo_port: str | None = None,
              timeout_s: float = 10.0) -> FirmwareProcess:
        """Start the firmware; in lockstep mode its clock and servo bus are ours."""
        workdir = tempfile.TemporaryDirectory(prefix="uavarm-fw-")
        args = [str(native_program()), "--host-pty",
                "--host-link-symlink", os.path.join(workdir.name, "host-link"),
                "--params", os.path.join(workdir.name, "params.bin")]
        server = None
        if lockstep:
            sock_path = os.path.join(workdir.name, "lockstep.sock")
            server = LockstepServer(sock_path)
            args += ["--lockstep", sock_path]
        elif servo_port is not None:
            args += ["--servo-port", servo_port]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)
        try:
            if server is not None:
                server.accept(timeout_s)
            assert proc.stdout is not None
            line = proc.stdout.readline().decode().strip()
            if not line.startswith("HOST_PTY "):
                raise LockstepError(f"the firmware did not report its host pty: {line!r}")
        except BaseException:
            proc.kill()
            proc.wait()
            if server is not None:
                server.close()
            workdir.cleanup()
            raise
        return cls(proc, line.split(" ", 1)[1], server, workdir)

    @property
    def host_link_path(self) -> str:
        """A stable path to the host link (a symlink the firmware refreshes on restart)."""
        return os.path.join(self.workdir.name, "host-link")

    def stop(self) -> int:
        """End the firmware process and clean up; returns its exit code."""
        if self.lockstep is not None:
            self.lockstep.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()
        self.workdir.cleanup()
        return int(self.process.returncode)
