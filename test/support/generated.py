"""A generated section of a hand-written doc: the text between two marker comments, read and rewritten."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


def documented(doc: Path, begin: str, end: str) -> str:
    """The section as the doc has it, markers included ("" when the doc has no such section)."""
    text = doc.read_text()
    return text[text.index(begin):text.index(end) + len(end)] if begin in text and end in text else ""


def write(doc: Path, begin: str, end: str, block: str) -> None:
    """Put ``block`` (markers included) in place of the section, or append it when the doc has none."""
    text, old = doc.read_text(), documented(doc, begin, end)
    doc.write_text(text.replace(old, block) if old else text.rstrip("\n") + "\n\n" + block + "\n")


@dataclass(frozen=True)
class Section:
    """One generated section of a doc: where it is, its markers, and the function that makes its text."""

    doc: Path
    begin: str
    end: str
    content: Callable[[], str]

    def block(self) -> str:
        """The section as it should be, markers included."""
        return f"{self.begin}\n{self.content()}\n{self.end}"

    def documented(self) -> str:
        return documented(self.doc, self.begin, self.end)

    def main(self, argv: list[str]) -> None:
        """``--write``: rewrite the section in the doc; else print its text."""
        if "--write" in argv:
            write(self.doc, self.begin, self.end, self.block())
        else:
            print(self.content())
