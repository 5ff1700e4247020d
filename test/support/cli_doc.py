"""docs/cli.md's reference section, generated from the ``bridge-monitor`` argparse parsers (one source for flags).

    .venv/bin/python test/support/cli_doc.py --write   # rewrite the reference section of docs/cli.md

The usage lines and option tables are rendered here from the parsers' actions (not argparse's own help text,
whose layout differs between Python 3.10 and 3.13), so the section is the same on every supported Python.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path

from bridge_monitor.cli import build_parser

try:
    from support import generated
except ModuleNotFoundError:  # run as a script: test/support/ itself is on the path
    import generated  # type: ignore[no-redef]

DOC = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
BEGIN, END = "<!-- cli: begin (test/support/cli_doc.py --write) -->", "<!-- cli: end -->"


def commands(parser: argparse.ArgumentParser | None = None, prog: str = "bridge-monitor",
             summary: str = "") -> Iterator[tuple[str, str, argparse.ArgumentParser]]:
    """(command line, one-line summary, parser) of every leaf command, in ``--help``'s order."""
    parser = build_parser() if parser is None else parser
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prog, summary, parser
        return
    helps = {c.dest: c.help or "" for c in subs[0]._choices_actions}
    for name, child in subs[0].choices.items():
        yield from commands(child, f"{prog} {name}", helps.get(name, ""))


def _metavar(action: argparse.Action) -> str:
    if action.metavar is not None:
        return action.metavar if isinstance(action.metavar, str) else " ".join(action.metavar)
    if action.choices is not None:
        return "{" + ",".join(map(str, action.choices)) + "}"
    return action.dest.upper() if action.option_strings else action.dest


def _argument(action: argparse.Action) -> str:
    """How the action's value is written: '' for a flag, else METAVAR with its repetition."""
    if action.nargs == 0:
        return ""
    m = _metavar(action)
    return {"?": f"[{m}]", "*": f"[{m} ...]", "+": f"{m} [{m} ...]"}.get(action.nargs, m)  # type: ignore[arg-type]


def _shown(action: argparse.Action) -> bool:
    return action.help != argparse.SUPPRESS and not isinstance(action, argparse._HelpAction)


#: Usage lines are wrapped at this width, continuation lines indented under the first option.
WIDTH = 110


def _wrap(prog: str, parts: list[str]) -> str:
    lines, line = [], prog
    for part in parts:
        if len(line) + 1 + len(part) > WIDTH and line.strip():
            lines.append(line)
            line = " " * len(prog)
        line += " " + part
    return "\n".join([*lines, line])


def usage(prog: str, parser: argparse.ArgumentParser) -> str:
    """The command's usage: positionals and options in the parser's order, optional ones in brackets."""
    parts = []
    for a in parser._actions:
        if not _shown(a):
            continue
        if not a.option_strings:
            parts.append(_argument(a))
            continue
        name = next((o for o in a.option_strings if o.startswith("--")), a.option_strings[0])
        flag = " ".join(x for x in (name, _argument(a)) if x)
        parts.append(flag if a.required else f"[{flag}]")
    return _wrap(prog, parts)


def _default(action: argparse.Action) -> str:
    d = action.default
    if action.nargs == 0 or d is None or d == [] or d == argparse.SUPPRESS or not action.option_strings:
        return ""
    return f"`{d}`"


def _help(action: argparse.Action, prog: str) -> str:
    text = " ".join((action.help or "").split())
    if "%(" in text:
        text = text % {**vars(action), "prog": prog}
    return text.replace("|", "\\|")


def section(prog: str, summary: str, parser: argparse.ArgumentParser) -> str:
    rows = ["| argument | default | meaning |", "|---|---|---|"]
    for a in parser._actions:
        if _shown(a):
            names = ", ".join(f"`{o}{' ' + _argument(a) if _argument(a) else ''}`" for o in a.option_strings) \
                or f"`{_argument(a)}`"
            rows.append(f"| {names.replace('|', chr(92) + '|')} | {_default(a)} | {_help(a, prog)} |")
    head = f"### `{prog}`\n\n" + (f"{summary[0].upper()}{summary[1:]}.\n\n" if summary else "")
    return head + f"```\n{usage(prog, parser)}\n```\n\n" + "\n".join(rows)


def reference() -> str:
    return "\n\n".join(section(*c) for c in commands())


SECTION = generated.Section(DOC, BEGIN, END, reference)
block, documented = SECTION.block, SECTION.documented

if __name__ == "__main__":
    SECTION.main(sys.argv)
