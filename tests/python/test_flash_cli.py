"""``uavarm flash`` end to end: a real file, a pty board, and refusals that send nothing."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from test_flash_fake import FakeBoard
from test_flash_image import make_image

from uavarm.cli import main


def test_flash_command_uploads_a_file_to_the_named_port(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = make_image(4100)
    path = tmp_path / "firmware.bin"
    path.write_bytes(data)
    with FakeBoard(data) as board:
        assert main(["flash", "--port", board.path, str(path)]) == 0
        deadline = time.monotonic() + 2
        while "AT&GO" not in board.events and time.monotonic() < deadline:
            time.sleep(0.01)
        assert board.errors == []
        assert board.events[-1] == "AT&GO"
    err = capsys.readouterr().err
    assert "flashed 4100 bytes" in err


def test_flash_command_refuses_a_foreign_image_and_sends_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bootloader_dump.bin"
    path.write_bytes(make_image(4096, reset=0x0800_0131))  # linked at 0x08000000
    with FakeBoard(None) as board:
        assert main(["flash", "--port", board.path, str(path)]) == 2
        time.sleep(0.2)
        assert bytes(board.received) == b""
    assert "refusing" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("image", "why"),
    [
        (make_image(4096, id_block=False), "no image id block after the vector table"),
        (make_image(4096, schema_hash=0x0BAD5EED), "built from another protocol schema"),
        (make_image(4096)[:-8], "truncated or extended"),
    ],
    ids=["no-id-block", "other-schema", "truncated"],
)
def test_flash_command_refuses_an_image_without_a_valid_id_block_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], image: bytes, why: str
) -> None:
    path = tmp_path / "firmware.bin"
    path.write_bytes(image)
    with FakeBoard(None) as board:
        assert main(["flash", "--port", board.path, str(path)]) == 2
        time.sleep(0.2)
        assert bytes(board.received) == b""  # not even the reset request
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "uavarm flash: refusing" in err and why in err, err


def test_flash_command_reports_a_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["flash", "--port", "/dev/null", str(tmp_path / "none.bin")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_flash_command_reports_no_board_for_port_auto(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from serial.tools import list_ports

    monkeypatch.setattr(list_ports, "comports", lambda: [])
    path = tmp_path / "firmware.bin"
    path.write_bytes(make_image(1000))
    assert main(["flash", str(path)]) == 1
    assert "no OpenCM 9.04" in capsys.readouterr().err
