"""A generated section of a hand-written doc: the text between two marker comments, read and rewritten."""

from __future__ import annotations

from pathlib import Path


def documented(doc: Path, begin: str, end: str) -> str:
    """The section as the doc has it, markers included ("" when the doc has no such section)."""
    text = doc.read_text()
    return text[text.index(begin):text.index(end) + len(end)] if begin in text and end in text else ""


def write(doc: Path, begin: str, end: str, block: str) -> None:
    """Put ``block`` (markers included) in place of the section, or append it when the doc has none."""
    text, old = doc.read_text(), documented(doc, begin, end)
    doc.write_text(text.replace(old, block) if old else text.rstrip("\n") + "\n\n" + block + "\n")


def main(argv: list[str], doc: Path, begin: str, end: str, block: str, plain: str) -> None:
    """A generator script: ``--write`` puts ``block`` into the doc; without it, ``plain`` is printed."""
    if "--write" in argv:
        write(doc, begin, end, block)
    else:
        print(plain)
