"""The package's layout as its code says it: layers, the import graph, and the module tree of docs/architecture.md.

    .venv/bin/python test/support/layout.py --write   # rewrite the tree in docs/architecture.md
"""

from __future__ import annotations

import ast
import sys
import textwrap
from pathlib import Path

try:
    from support import generated
except ModuleNotFoundError:  # run as a script: test/support/ itself is on the path
    import generated  # type: ignore[no-redef]

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "bridge_monitor"
DOC = ROOT / "docs" / "architecture.md"
BEGIN, END = "<!-- layout: begin (test/support/layout.py --write) -->", "<!-- layout: end -->"
#: Bottom to top, in the order data flows. The package root holds what every layer shares; a layer
#: imports only layers below it.
LAYERS = ("", "estimation", "records", "msgs", "simulation", "sync", "rosbag_io", "assessing", "history",
          "dashboard", "studies", "ros", "cli")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports() -> dict[str, set[str]]:
    """Module -> the package modules it imports (every import statement, also those inside functions)."""
    mods = modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
            else:
                continue
            for t in targets:
                while t and t not in mods:  # `from pkg import name`: the module, else its package
                    t = t.rpartition(".")[0]
                if t and t != name and t.startswith("bridge_monitor"):
                    found.add(t)
        graph[name] = {t for t in found if not name.startswith(t + ".")}  # not its own packages' __init__
    return graph


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and (PACKAGE / parts[1]).is_dir() else ""


def _summary(path: Path) -> str:
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    return " ".join(doc.split("\n\n")[0].split())


def tree(width: int = 118) -> str:
    """Every module with the first paragraph of its docstring, packages in layer order."""
    lines = ["bridge_monitor/"]
    mods = modules()

    def entry(indent: int, label: str, text: str) -> None:
        col = 30
        head = " " * indent + label
        wrapped = textwrap.wrap(text, width - col) or [""]
        lines.append(head.ljust(col - 1) + " " + wrapped[0] if len(head) < col - 1 else head)
        if len(head) >= col - 1:
            lines.append(" " * col + wrapped[0])
        lines.extend(" " * col + w for w in wrapped[1:])

    for name, path in mods.items():  # the root's modules
        if name.count(".") == 1 and path.name != "__init__.py":
            entry(2, path.name, _summary(path))
    for lay in LAYERS[1:]:
        pkg = PACKAGE / lay
        entry(2, f"{lay}/", _summary(pkg / "__init__.py"))
        for path in sorted(pkg.rglob("*.py")):
            rel = path.relative_to(pkg)
            if rel.name == "__init__.py" and len(rel.parts) == 1:
                continue
            label = f"{rel.parent.name}/" if rel.name == "__init__.py" else rel.name
            entry(4 + 2 * (len(rel.parts) - 1) - (2 if rel.name == "__init__.py" else 0), label, _summary(path))
    return "\n".join(lines)


def block() -> str:
    return f"{BEGIN}\n```\n{tree()}\n```\n{END}"


def documented() -> str:
    return generated.documented(DOC, BEGIN, END)


if __name__ == "__main__":
    generated.main(sys.argv, DOC, BEGIN, END, block(), tree())
