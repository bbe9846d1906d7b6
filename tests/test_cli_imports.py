"""The command line imports only the module of the command given."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import main

ROOT = Path(main.__file__).resolve().parent


def _modules_after(argv: list[str]) -> set[str]:
    """The modules imported by parsing argv in a fresh interpreter (the parse only)."""
    code = ("import json, sys, main; main.build_parser(main.command_of(sys.argv[1:]) or '')"
            ".parse_known_args(sys.argv[1:]); print(json.dumps(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code, *argv], cwd=ROOT, capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout))


def test_the_command_is_read_from_the_first_word():
    assert main.command_of(["play", "--headless"]) == "play"
    assert main.command_of(["--help"]) is None and main.command_of([]) is None
    assert main.command_of(["plays"]) is None


def test_a_command_parses_its_own_options_only():
    args = main.build_parser("report").parse_args(["report", "SESSION"])
    assert args._run.__module__ == "game.cli_report"
    with pytest.raises(SystemExit):  # another command's options are not known
        main.build_parser("report").parse_args(["play", "--headless"])


@pytest.mark.slow
def test_the_listing_and_a_command_import_no_other_command():
    others = {module for module, _ in main.SUBCOMMANDS.values()}
    assert not others & _modules_after([])
    loaded = _modules_after(["play", "--headless"])
    assert others & loaded == {"game.cli_play"}
    assert "scipy.signal" not in loaded and "tracking.evaluation" not in loaded
