"""What the code reports, read from its source (ast): the /diagnostics keys the nodes publish and the reason
templates of refused passes, samples and files, for docs/troubleshooting.md's test.

    .venv/bin/python test/support/reasons.py   # print every key and template, by module

A template is the string with each ``{...}`` placeholder written ``…``: ``vehicle_…: fell silent on …``.
"""

from __future__ import annotations

import ast
import functools
import re
from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "bridge_monitor"

#: Where refusal reasons are made: the sync core, the estimator's stages and checks, bags, the history.
REASON_MODULES = ("sync/faults.py", "sync/window.py", "sync/crossing.py", "sync/channels.py", "sync/passes.py",
                  "sync/route_passes.py", "estimation/stages.py", "estimation/pipeline.py",
                  "estimation/missing_samples.py", "estimation/conditions.py", "estimation/clocks.py",
                  "assessing/route_baselines.py", "assessing/assessor.py", "rosbag_io/reader.py",
                  "rosbag_io/offline.py", "rosbag_io/repair.py", "rosbag_io/writer.py", "rosbag_io/mcap_check.py",
                  "history/store.py", "history/postgres.py", "history/location.py", "history/alarm.py")
#: Calls whose string arguments are reasons (a fault found, a pass dropped or unassessable), and how many leading
#: arguments are something else (Found's counter name, fault's vehicle).
REASON_CALLS = {"Found": 1, "Unassessable": 0, "fault": 1, "event": 1, "restarted": 2}
#: Lists of reasons that are joined into one (conditions.check's ``outside``).
REASON_LISTS = {"outside", "reasons"}


@functools.cache
def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text())


def template(node: ast.expr) -> str | None:
    """The template of a str constant or f-string (None for anything else)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else "…" for v in node.values)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):  # "a " + f"b {x}"
        left, right = template(node.left), template(node.right)
        return None if left is None or right is None else left + right
    return None


def _name(func: ast.expr) -> str:
    return func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""


def _strings(nodes, words: int = 1) -> Iterator[str]:
    """The templates of ``nodes`` with at least ``words`` literal words (a reason says something itself; ``"…
    (……)"`` only joins others)."""
    for n in nodes:
        t = template(n)
        if t is not None and len(re.findall(r"[A-Za-z]{2,}", t)) >= words:
            yield t


def _functions(tree: ast.AST) -> Iterator[ast.FunctionDef]:
    yield from (n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef))


def _returns_text(fn: ast.FunctionDef) -> bool:
    """A function that says why (``-> str`` or ``-> str | None``), e.g. faults.PassFaults.silence."""
    return fn.returns is not None and "str" in ast.unparse(fn.returns) and fn.name not in ("__str__", "__repr__")


def reason_templates() -> dict[str, list[str]]:
    """Module -> the reason templates it makes, in source order, each once."""
    out: dict[str, list[str]] = {}
    for rel in REASON_MODULES:
        tree = _tree(PACKAGE / rel)
        found: list[str] = []
        for fn in _functions(tree):
            named = {}  # why = f"..." -> raise Unassessable(why)
            for n in ast.walk(fn):
                if isinstance(n, ast.Assign) and len(n.targets) == 1 and isinstance(n.targets[0], ast.Name):
                    named.setdefault(n.targets[0].id, []).append(n.value)
            for n in ast.walk(fn):
                if isinstance(n, ast.Call) and _name(n.func) in REASON_CALLS:
                    given = n.args[REASON_CALLS[_name(n.func)]:]
                    args = [a for a in given if not isinstance(a, ast.Name)]
                    args += [v for a in given if isinstance(a, ast.Name) for v in named.get(a.id, [])]
                    found += _strings(args, 2)
                elif isinstance(n, ast.Call) and _name(n.func) == "append" and \
                        isinstance(n.func.value, ast.Name) and n.func.value.id in REASON_LISTS:  # type: ignore[attr-defined]
                    found += _strings(n.args, 2)
                elif isinstance(n, ast.Raise) and isinstance(n.exc, ast.Call):
                    found += _strings(n.exc.args, 2)
                elif isinstance(n, ast.Return) and n.value is not None and _returns_text(fn):
                    found += _strings([n.value], 2)
        out[rel] = list(dict.fromkeys(found))
    return out


# --- /diagnostics ---------------------------------------------------------------------------------------------


def _dict_keys(fn: ast.AST) -> Iterator[str]:
    """String keys a function puts in dicts: literals, comprehensions, ``vals["k"] = ...``."""
    for n in ast.walk(fn):
        if isinstance(n, ast.Dict):
            yield from _strings(k for k in n.keys if k is not None)
        elif isinstance(n, ast.DictComp):
            yield from _strings([n.key])
        elif isinstance(n, ast.Assign):
            for t in n.targets:
                if isinstance(t, ast.Subscript):
                    yield from _strings([t.slice])


def _defined(name: str) -> list[ast.AST]:
    """Every function of the package named ``name`` (``_pass_values``, ``diagnostic_values``)."""
    out: list[ast.AST] = []
    for f in sorted(PACKAGE.rglob("*.py")):
        out += [fn for fn in _functions(_tree(f)) if fn.name == name]
    return out


def _counter_fields() -> list[str]:
    """The per-vehicle counters (faults.VehicleStats, whose ``as_dict`` the sync node publishes)."""
    tree = _tree(PACKAGE / "sync" / "faults.py")
    for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
        if any(isinstance(f, ast.FunctionDef) and f.name == "as_dict" for f in cls.body):
            return [s.target.id for s in cls.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)]
    raise AssertionError("no counters class with as_dict in sync/faults.py")


def diagnostic_keys() -> dict[str, list[str]]:
    """Node module -> the keys of the values it publishes on /diagnostics: those of every function that calls
    ``.status(task, level, message, values)``, and of the helpers it calls to make them (``*_values``,
    ``as_dict``)."""
    out: dict[str, list[str]] = {}
    for f in sorted((PACKAGE / "ros").glob("*_node.py")):
        keys: list[str] = []
        for fn in _functions(_tree(f)):
            calls = [n for n in ast.walk(fn) if isinstance(n, ast.Call)]
            if not any(_name(c.func) == "status" and len(c.args) == 4 for c in calls):
                continue
            keys += _dict_keys(fn)
            for c in calls:
                helper = _name(c.func)
                if helper == "as_dict":
                    keys += _counter_fields()
                elif helper.endswith("_values"):
                    for d in _defined(helper):
                        keys += _dict_keys(d)
        if keys:
            out[f.name] = list(dict.fromkeys(keys))
    return out


if __name__ == "__main__":
    for title, found in (("diagnostic keys", diagnostic_keys()), ("reasons", reason_templates())):
        print(f"== {title}")
        for module, items in found.items():
            print(f"-- {module} ({len(items)})")
            for item in items:
                print(f"   {item}")
