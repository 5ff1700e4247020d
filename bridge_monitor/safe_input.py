"""Safe input: every file and YAML text a user or peer hands in goes through here (core, no rclpy).

Files: only regular files below a size bound. YAML: 1.2, safe, with bounds on nesting, size and
scalars, and no aliases or tags (the hardened loader of scenarios, route files and ``--set`` values).


Paths that users or peers name (a baseline JSON, a bag's metadata.yaml, a bag's storage files)
may be a FIFO, a device (``/dev/zero``), a directory, or a file far too large to read. Every
check here opens the path with ``O_NONBLOCK`` (a FIFO then neither blocks the caller nor waits
for a writer), looks at the open descriptor's ``fstat`` (no race between the check and the
read), and refuses anything that is not a regular file of at most ``max_bytes`` bytes.

YAML out: :func:`yaml_dump` is the project's one writer (scenario texts, bag metadata), ruamel.yaml like the
reader, its text the same as PyYAML's ``safe_dump`` wrote for the project's trees.

Errors are one line, ``cannot read <what> <path>: <reason>``, where the reason is one of a few
fixed phrases (``no such file``, ``permission denied``, ``not a regular file``, ``larger than
...``): never the file's contents.
"""

from __future__ import annotations

import errno
import io
import math
import os
import stat
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError
from ruamel.yaml.events import (
    AliasEvent,
    CollectionEndEvent,
    CollectionStartEvent,
    DocumentStartEvent,
    ScalarEvent,
)
from ruamel.yaml.nodes import ScalarNode
from ruamel.yaml.representer import SafeRepresenter
from ruamel.yaml.resolver import VersionedResolver

from bridge_monitor.errors import InputError, ScenarioError

MiB = 1 << 20
#: Default bound for small files read whole (baseline JSON, bag metadata, scenario YAML).
SMALL_FILE_MAX = 16 * MiB

# keyed by OSError.errno, which is None for errors not from the OS
_REASONS: dict[int | None, str] = {
    errno.ENOENT: "no such file",
    errno.ENOTDIR: "no such file",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.ELOOP: "too many symbolic links",
    errno.ENAMETOOLONG: "name too long",
}


def _size_text(n: int) -> str:
    return f"{n // MiB} MiB" if n % MiB == 0 else f"{n} bytes"


def _fail(what: str, path, reason: str) -> InputError:
    return InputError(f"cannot read {what} {path}: {reason}")


def _open_regular(path, what: str, max_bytes: int | None) -> tuple[int, int]:
    """-> (fd, size) of a regular file of at most ``max_bytes``; InputError otherwise."""
    try:
        fd = os.open(os.fspath(path), os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise _fail(what, path, _REASONS.get(exc.errno, "cannot open")) from None
    except ValueError:  # a NUL in the name (a path from a message or a file, not a shell)
        raise _fail(what, repr(os.fspath(path)), "a NUL byte in the name") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _fail(what, path, "not a regular file")
        if max_bytes is not None and st.st_size > max_bytes:
            raise _fail(what, path, f"larger than {_size_text(max_bytes)} ({st.st_size} bytes)")
    except BaseException:
        os.close(fd)
        raise
    return fd, st.st_size


def check_regular_file(path, what: str = "file", max_bytes: int | None = SMALL_FILE_MAX) -> Path:
    """Refuse ``path`` unless it is a regular file of at most ``max_bytes`` bytes (None: no bound).

    Parameters
    ----------
    path : str or os.PathLike
        The file to check; it is opened (non-blocking) and closed again, nothing is read.
    what : str
        What the file is, for the message (``baseline``, ``bag metadata``).
    max_bytes : int or None
        Largest accepted size.

    Returns
    -------
    Path
        ``path`` as a Path.

    Raises
    ------
    InputError
        ``cannot read <what> <path>: <reason>``.
    """
    fd, _ = _open_regular(path, what, max_bytes)
    os.close(fd)
    return Path(path)


def read_bytes(path, what: str = "file", max_bytes: int | None = SMALL_FILE_MAX) -> bytes:
    """The contents of a regular file of at most ``max_bytes`` bytes (see ``check_regular_file``).

    Reads at most the size ``fstat`` gave at opening (plus one byte to notice growth), so a file
    that grows while it is read cannot make this allocate more than the bound.
    """
    fd, size = _open_regular(path, what, max_bytes)
    try:
        with os.fdopen(fd, "rb", closefd=True) as fh:
            data = fh.read(size + 1)
    except OSError as exc:
        raise _fail(what, path, _REASONS.get(exc.errno, "read error")) from None
    if len(data) > size:
        raise _fail(what, path, "changed while read")
    return data


def read_private_bytes(path, what: str, max_bytes: int) -> bytes:
    """``read_bytes`` of a secret (a key): also refused when the group or others may read or write it."""
    fd, size = _open_regular(path, what, max_bytes)
    unowned: int | None = fd  # closed here until the file object owns it
    try:
        mode = stat.S_IMODE(os.fstat(fd).st_mode)
        if mode & 0o077:
            raise _fail(what, path, f"readable or writable by group or others (mode {mode:04o}); chmod 600 it")
        with os.fdopen(fd, "rb", closefd=True) as fh:
            unowned = None
            data = fh.read(size + 1)
    except OSError as exc:
        raise _fail(what, path, _REASONS.get(exc.errno, "read error")) from None
    finally:
        if unowned is not None:
            os.close(unowned)
    if len(data) > size:
        raise _fail(what, path, "changed while read")
    return data


def read_text(path, what: str = "file", max_bytes: int | None = SMALL_FILE_MAX) -> str:
    """``read_bytes`` decoded as UTF-8; InputError (without the contents) when it is not UTF-8."""
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _fail(what, path, f"not UTF-8 text (byte {exc.start})") from None


def path_kind(path) -> str:
    """'dir', 'file' (regular), 'missing' or 'other' (FIFO, device, socket), following symlinks,
    without opening the path."""
    try:
        mode = os.stat(os.fspath(path)).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return "missing"
    except OSError:
        return "other"
    if stat.S_ISDIR(mode):
        return "dir"
    return "file" if stat.S_ISREG(mode) else "other"


# --- YAML 1.2 text as people type it, bounded ---------------------------------------------------------

#: Input bounds: refused with a one-line error instead of exhausting time or memory.
MAX_TEXT_BYTES = 1 << 20  # a scenario or route file is a few hundred bytes to a few kB
MAX_YAML_DEPTH = 16  # the scenario schema nests 4 deep (damage items, profiles)
MAX_YAML_EVENTS = 10_000  # a full scenario has ~100 nodes, 100 damages ~1000
#: Longest scalar (characters). Python refuses to convert integers of more than 4300 digits (ValueError),
#: and an integer beyond ~1.8e308 (309 digits, 0x + 256 hex digits) to float (OverflowError); 250
#: characters keep every integer below 16**248 = 2**992, and the longest name (200) fits.
MAX_YAML_SCALAR = 250


def _yaml_12():
    loader = YAML(typ="safe", pure=True)
    loader.version = (1, 2)  # 3.0e10 and 1e2 are floats, yes/no/on are strings, 0454 is decimal
    return loader


def _check_events(loader, text: str, where: str, max_scalar: int | None = MAX_YAML_SCALAR,
                  max_events: int | None = MAX_YAML_EVENTS) -> None:
    """Refuse aliases (no anchor bomb can expand), other YAML versions, explicit tags (``!!float``:
    ruamel's tag constructors raise on odd values, e.g. IndexError for an empty ``!!float``), deep
    nesting, huge documents and overlong scalars before composing."""
    depth = 0
    for count, event in enumerate(loader.parse(text)):
        if isinstance(event, AliasEvent):
            raise ScenarioError(f"{where}: YAML aliases (*{event.anchor}) are not supported")
        if isinstance(event, DocumentStartEvent) and event.version not in (None, (1, 2)):
            version = ".".join(map(str, event.version))
            raise ScenarioError(f"{where}: '%YAML {version}' is not supported (YAML 1.2 only)")
        if isinstance(event, (ScalarEvent, CollectionStartEvent)) and event.tag is not None:
            raise ScenarioError(f"{where}: cannot parse YAML: explicit tags ({event.tag}) are not supported")
        if isinstance(event, CollectionStartEvent):
            depth += 1
            if depth > MAX_YAML_DEPTH:
                raise ScenarioError(f"{where}: nested deeper than {MAX_YAML_DEPTH} levels")
        elif isinstance(event, CollectionEndEvent):
            depth -= 1
        elif isinstance(event, ScalarEvent) and max_scalar is not None and len(event.value) > max_scalar:
            raise ScenarioError(f"{where}: a value of {len(event.value)} characters (at most {max_scalar})")
        if max_events is not None and count > max_events:
            raise ScenarioError(f"{where}: more than {MAX_YAML_EVENTS} YAML nodes")


def yaml_load(text: str, where: str, bounded: bool = True):
    """YAML 1.2 (safe) of a scenario file or ``--set`` value; any problem is a one-line ScenarioError.

    ``bounded=False`` (a bag's metadata.yaml, whose size the file read bounds: it carries the scenario as one
    long string and one entry per storage file) keeps the refusal of aliases, tags and deep nesting but not the
    bounds on scalars and node count."""
    loader = _yaml_12()
    try:
        if bounded:
            _check_events(loader, text, where)
        else:
            _check_events(loader, text, where, max_scalar=None, max_events=None)
        return loader.load(text)
    except YAMLError as exc:
        text = " ".join(str(exc).split()).split(" To suppress this check")[0]  # ruamel's duplicate-key advice
        raise ScenarioError(f"{where}: cannot parse YAML: {text}") from None
    except (ValueError, OverflowError) as exc:  # ruamel's constructors, e.g. a date 2001-13-01
        raise ScenarioError(f"{where}: cannot parse YAML: {exc}") from None


def read_text_file(path: Path, what: str, limit: int = MAX_TEXT_BYTES) -> str:
    """``read_text`` of a scenario or route file: the same checks, refused as a ScenarioError."""
    try:
        return read_text(path, what, limit)
    except InputError as exc:
        raise ScenarioError(str(exc)) from None


class _Representer(SafeRepresenter):
    """Floats always with a dot or an exponent after one (``1.0e-05``, not ``1e-05``, which YAML 1.1 reads as a
    string), as PyYAML writes them."""

    def represent_float(self, data: float) -> Any:
        if math.isnan(data):
            text = ".nan"
        elif math.isinf(data):
            text = ".inf" if data > 0 else "-.inf"
        else:
            text = repr(data).lower()
            if "." not in text and "e" in text:
                text = text.replace("e", ".0e", 1)
        return self.represent_scalar("tag:yaml.org,2002:float", text)


_Representer.add_representer(float, _Representer.represent_float)


class _BothVersions(VersionedResolver):
    """A string is written plain only when YAML 1.1 (PyYAML, yaml-cpp's rosbag2) and YAML 1.2 (ruamel,
    rosbags, :func:`yaml_load`) both read it back as a string: ``'yes'`` (1.1: a bool) and ``'1e5'`` (1.2: a
    float) are quoted."""

    _version: tuple[int, int] = (1, 2)

    @property
    def processing_version(self) -> Any:
        return self._version

    def resolve(self, kind: Any, value: Any, implicit: Any) -> Any:
        if kind is not ScalarNode or not implicit[0]:
            return super().resolve(kind, value, implicit)
        tags = []
        for self._version in ((1, 1), (1, 2)):
            tags.append(super().resolve(kind, value, implicit))
        del self._version
        return next((t for t in tags if t != self.DEFAULT_SCALAR_TAG), tags[0])


def yaml_dump(tree: Any, sort_keys: bool = False) -> str:
    """YAML block text of a plain tree (dicts, lists, str, int, float, bool, None): the project's one YAML writer.

    Parameters
    ----------
    tree : Any
        The data; mappings keep their order unless ``sort_keys``.
    sort_keys : bool
        Sort every mapping's keys (bag metadata, as rosbag2 and the project's bags have them).

    Returns
    -------
    str
        The text, ASCII only (other characters escaped), lines of at most 80 characters where they can be
        broken: what PyYAML's ``safe_dump(tree, sort_keys=sort_keys)`` gives for the project's trees.
    """
    dumper = YAML(typ="safe", pure=True)
    dumper.Representer = _Representer
    dumper.Resolver = _BothVersions
    dumper.default_flow_style = False
    dumper.allow_unicode = False
    dumper.sort_base_mapping_type_on_output = sort_keys  # type: ignore[assignment]
    out = io.StringIO()
    dumper.dump(tree, out)
    return out.getvalue()
