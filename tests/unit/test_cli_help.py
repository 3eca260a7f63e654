"""`ultraswarm --help` and every subcommand's --help explain themselves and exit 0."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ultraswarm.cli import SUBCOMMANDS

pytestmark = pytest.mark.unit


def _help(*args: str) -> str:
    out = subprocess.run(
        [sys.executable, "-m", "ultraswarm", *args, "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_top_level_help_lists_every_subcommand() -> None:
    text = _help()
    for name in SUBCOMMANDS:
        assert name in text


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_subcommand_help(name: str) -> None:
    assert _help(name).startswith(f"usage: ultraswarm {name}")


def test_unknown_subcommand_is_a_clear_error() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "ultraswarm", "fly"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and "unknown subcommand 'fly'" in out.stderr
