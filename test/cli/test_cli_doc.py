"""docs/cli.md says what the parsers accept: its reference section is generated from them, and its hand-written
forms name only options that exist."""

from __future__ import annotations

import re

from support import cli_doc


def _options() -> dict[str, set[str]]:
    """Command line (``bridge-monitor baseline build``) -> its option strings."""
    return {prog: {o for a in parser._actions for o in a.option_strings} for prog, _, parser in cli_doc.commands()}


def test_cli_md_reference_is_the_parsers():
    """Fails when a flag, a default or a help text changed without ``make docs`` (test/support/cli_doc.py)."""
    assert cli_doc.documented() == cli_doc.block(), "docs/cli.md is stale: run test/support/cli_doc.py --write"


def test_reference_lists_every_command_and_option_that_help_prints():
    """Independent of the renderer: every option argparse's own ``--help`` prints is in the command's section."""
    reference = cli_doc.documented()
    sections = dict(re.findall(r"^### `([^`]+)`\n(.*?)(?=^### |\Z)", reference, re.M | re.S))
    for prog, _, parser in cli_doc.commands():
        assert prog in sections, prog
        option_lines = re.findall(r"^  (-\S.*)$", parser.format_help(), re.M)  # "  -s S, --scenario S  help"
        printed = {f for line in option_lines for f in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", line.split("  ")[0])}
        listed = set(re.findall(r"`(--?[a-z][\w-]*)", sections[prog]))
        assert printed - {"-h", "--help"} <= listed, (prog, printed - listed)


def test_hand_written_forms_name_only_existing_options():
    """Each ``bridge-monitor CMD ...`` line of the hand-written synopsis uses options that CMD has."""
    text = cli_doc.DOC.read_text().split(cli_doc.BEGIN)[0]
    synopsis = text.split("```sh", 1)[1].split("```", 1)[0]
    options, prog = _options(), None
    for line in filter(str.strip, synopsis.splitlines()):
        m = re.match(r"bridge-monitor (\w+)(?: (\w+))?", line)
        if m:
            prog = next(p for p in (f"bridge-monitor {m[1]} {m[2]}", f"bridge-monitor {m[1]}") if p in options)
        assert prog is not None, line
        code = line.split("#", 1)[0]
        for flag in re.findall(r"(?<![\w-])(--[a-z][\w-]*)", code):
            assert flag in options[prog], f"{prog}: {flag} is not an option ({line.strip()})"
