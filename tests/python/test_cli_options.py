"""Options that several commands take are declared once, in uavarm.cliutil (issue 21).

Every command's parser (its actions' parsers included) is built and each shared option's
help is checked to be the shared helper's text, the command adding only its purpose.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from uavarm import cliutil
from uavarm.cli import SUBCOMMANDS, build_parser

# option -> the helper that declares it
SHARED: dict[str, Callable[..., None]] = {
    "--port": cliutil.add_port_option,
    "--config": cliutil.add_config_option,
    "--model": cliutil.add_model_option,
    "--out": cliutil.add_out_option,
    "--log-dir": cliutil.add_log_dir_option,
    "--seed": cliutil.add_seed_option,
    "--profile": cliutil.add_profile_option,
}


def _actions(parser: argparse.ArgumentParser, where: str) -> Iterator[tuple[str, Any]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _actions(sub, f"{where} {name}")
        else:
            yield where, action


def _every_action() -> list[tuple[str, Any]]:
    found = []
    for sub in SUBCOMMANDS:
        parser = build_parser([sub.name])
        found += list(_actions(parser, "uavarm"))
    return found


def _base(option: str) -> str:
    """The helper's help text before the command's purpose."""
    parser = argparse.ArgumentParser()
    SHARED[option](parser, "PURPOSE")
    (action,) = (a for a in parser._actions if option in a.option_strings)
    return str(action.help).split("PURPOSE")[0]


@pytest.mark.parametrize("option", sorted(SHARED))
def test_a_shared_option_has_one_help_text(option: str) -> None:
    base = _base(option)
    seen = [(where, a) for where, a in _every_action() if option in a.option_strings]
    assert len(seen) >= 2, f"{option}: not shared"
    for where, action in seen:
        assert str(action.help).startswith(base), (where, action.help)


def test_every_json_option_says_what_it_prints() -> None:
    seen = [(where, a) for where, a in _every_action() if "--json" in a.option_strings]
    assert len(seen) >= 8
    for where, action in seen:
        assert str(action.help).startswith("print ") and action.help.endswith(
            " as one JSON object"
        ), (where, action.help)


def test_the_port_help_names_the_boards_usb_id() -> None:
    from uavarm.host.link.ports import BOARD_PID, BOARD_VID

    assert f"{BOARD_VID:04X}:{BOARD_PID:04X}" in _base("--port")
