"""Every ``prefvec`` command line the docs show uses options that command has.

A doc that tells users to run ``prefvec evaluate TRIAL --heads ...`` when the option is
``--policy`` sends them to a one-line error. The commands are read from the tracked Markdown
files, the tuned examples and the Makefile: inline code spans and code lines (with their ``\\``
continuations), up to a shell comment.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rllib_prefvec.harness.cli import build_parser
from tests.test_repository_references import tracked_text_files

COMMAND = re.compile(r"prefvec (train|compare|report|evaluate)\b")
OPTION = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")


def subcommand_options() -> dict[str, set[str]]:
    parser = build_parser()
    subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {name: {flag for action in sub._actions for flag in action.option_strings}
            for name, sub in subparsers.choices.items()}


def documented_commands(text: str) -> list[tuple[str, list[str]]]:
    """(subcommand, the options written after it) for each ``prefvec SUBCOMMAND`` in ``text``."""
    found = []
    lines = text.splitlines()
    for number, line in enumerate(lines):
        for match in COMMAND.finditer(line):
            rest = line[match.end():]
            inline = line[:match.start()].count("`") % 2 == 1
            if inline:
                rest = rest.split("`", 1)[0]
            else:
                following = number + 1
                while rest.rstrip().endswith("\\") and following < len(lines):
                    rest += " " + lines[following]
                    following += 1
            rest = re.split(r"\s#|\$\(|;|&&|\|", rest, maxsplit=1)[0]  # a comment or the next command
            found.append((match.group(1), OPTION.findall(rest)))
    return found


def test_the_reader_finds_options_and_stops_at_the_code_span_and_comment():
    text = ("Run `prefvec evaluate TRIAL --policy gpi --w -1000,1`, not --heads.\n"
            "    prefvec compare --env gridworld --algos dqn \\\n"
            "        --seeds 3   # add --resume to continue it\n")
    assert documented_commands(text) == [("evaluate", ["--policy", "--w"]), ("compare", ["--env", "--algos", "--seeds"])]
    options = subcommand_options()
    assert "--heads" not in options["evaluate"] and "--policy" in options["evaluate"]


DOCUMENTS = [p for p in tracked_text_files() if p.suffix in (".md", ".py") and "tests" not in p.parts
             or p.name == "Makefile"]


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: str(p.relative_to(Path(__file__).resolve().parent.parent)))
def test_every_documented_prefvec_command_uses_options_it_has(path):
    options = subcommand_options()
    unknown = [(command, option) for command, written in documented_commands(path.read_text())
               for option in written if option not in options[command]]
    assert not unknown, f"{path.name}: options that these prefvec commands do not have: {unknown}"
