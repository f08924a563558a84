"""Reading untrusted input files within bounds of time and memory.

Every file the tool reads on a user's behalf (scenarios, their ``extends:`` bases, study files,
MJCF models and their assets) goes through :func:`read_bounded`: only a regular file is opened
for reading (a folder, ``/dev/zero``, a FIFO or a socket is refused before anything blocks or
streams), and at most ``limit`` bytes are read. YAML goes through :func:`load_yaml`, a safe
loader that also bounds what aliases can do: the document's size *as expanded* (a "billion
laughs" file of a few hundred bytes expands to 10^9 nodes) and its nesting depth (deeper than
any key of the schema) are limited while the document is composed, before any Python object
is built. :func:`excerpt` quotes a value in an error message at a bounded length.

Every failure is an :class:`InputError` whose text completes a sentence about the file
("... is a folder, not a file"); the callers turn it into a ScenarioError naming the file and
the key.
"""

from __future__ import annotations

import os
import reprlib
import stat
import unicodedata
from pathlib import Path
from typing import Any

import yaml
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

__all__ = ["InputError", "read_bounded", "read_text", "load_yaml", "excerpt", "printable_name", "printable_text", "non_text_key",
           "MAX_YAML_BYTES", "MAX_YAML_NODES", "MAX_YAML_DEPTH"]

#: A scenario or study file larger than this is refused (the shipped ones are about 1 KiB).
MAX_YAML_BYTES = 1 << 20
#: Nodes of a YAML document counted with every alias expanded (a 100x100 matrix is 10^4).
MAX_YAML_NODES = 200_000
#: Nesting levels of a YAML document (the deepest schema key, events.0.perturb.mass.x, is 5).
MAX_YAML_DEPTH = 64


class InputError(ValueError):
    """A file or document that cannot be read within bounds; the text says why."""


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_bounded(path: str | Path, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    The file is opened non-blocking (a FIFO opens at once instead of waiting for a writer) and
    checked with fstat on the open descriptor (no race between the check and the read), then at
    most ``limit + 1`` bytes are read (a file that grows while read is still refused).
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError("does not exist") from None
    except NotADirectoryError:
        raise InputError("does not exist (a part of its path is not a folder)") from None
    except OSError as exc:
        raise InputError(f"cannot be opened: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = _kind(info.st_mode)
            raise InputError(f"is {kind}, not a file" if kind != "not a regular file" else "is not a regular file")
        if info.st_size > limit:
            raise InputError(f"is {info.st_size} bytes; at most {limit} bytes are read")
        data = _read_up_to(fd, limit + 1)
    except OSError as exc:
        raise InputError(f"cannot be read: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise InputError(f"holds more than {limit} bytes; at most {limit} bytes are read")
    return data


def _read_up_to(fd: int, n: int) -> bytes:
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, min(1 << 16, n - got))
        if not chunk:
            break
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def read_text(path: str | Path, limit: int = MAX_YAML_BYTES) -> str:
    """A bounded regular file read as UTF-8 text; a binary or non-UTF-8 file is refused."""
    data = read_bounded(path, limit)
    return decode_text(data)


def decode_text(data: bytes) -> str:
    """UTF-8 text (a leading byte-order mark is dropped); binary data is an InputError."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError("is UTF-16 text (it starts with a UTF-16 byte-order mark); save it as UTF-8")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise InputError(f"is a binary file (a NUL byte at offset {nul}), not YAML text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None
    return text.removeprefix("\ufeff")


class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader, composing with limits: the document's node count with every alias
    expanded, and its nesting depth. Each node's expanded size is computed once (aliases reuse
    it), so the check costs O(distinct nodes) however large the expansion would be."""

    def __init__(self, stream, max_nodes: int, max_depth: int):
        super().__init__(stream)
        self._max_nodes, self._max_depth = max_nodes, max_depth
        self._sizes: dict[int, int] = {}
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(AliasEvent):
            event = self.peek_event()
            target = self.anchors.get(event.anchor)
            if target is not None and id(target) not in self._sizes:
                raise yaml.composer.ComposerError(
                    None, None, f"the alias *{excerpt(event.anchor, 40)[1:-1]} refers to a node that contains it "
                    "(a recursive structure)", event.start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > self._max_depth:
                raise yaml.composer.ComposerError(
                    None, None, f"nested deeper than {self._max_depth} levels", self.peek_event().start_mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, MappingNode):
            _refuse_duplicate_keys(node, self)
        size = 1
        if isinstance(node, SequenceNode):
            size += sum(self._sizes[id(v)] for v in node.value)
        elif isinstance(node, MappingNode):
            size += sum(self._sizes[id(k)] + self._sizes[id(v)] for k, v in node.value)
        if size > self._max_nodes:
            raise yaml.composer.ComposerError(
                None, None, f"the document expands to more than {self._max_nodes} values "
                "(aliases repeat what they name)", node.start_mark)
        self._sizes[id(node)] = size
        return node

    def construct_yaml_int(self, node):
        try:
            return super().construct_yaml_int(node)
        except ValueError:  # more digits than Python converts (4300): said where, in YAML's terms
            raise yaml.constructor.ConstructorError(
                None, None, f"an integer of {len(str(node.value))} characters, more than a number can have here",
                node.start_mark) from None


_BoundedLoader.add_constructor("tag:yaml.org,2002:int", _BoundedLoader.construct_yaml_int)


#: the tags whose keys are compared by the value YAML reads (``yes`` and ``on`` are both true)
_VALUE_TAGS = {f"tag:yaml.org,2002:{t}" for t in ("bool", "int", "float", "null")}


def _as_read(value: object) -> str:
    """A key's value as YAML read it, in YAML's words."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    return "null" if value is None else f"the number {value!r}"


def _refuse_duplicate_keys(node: MappingNode, loader: "_BoundedLoader") -> None:
    """A key given twice in one mapping is an error naming it and both lines: YAML loaders keep
    the last silently (``timing:`` twice drops the first section whole). Keys are the same when
    YAML reads them as the same value (``yes`` and ``on``: true; ``1`` and ``0x1``), not only
    when written alike. The merge key ``<<`` is exempt: keys written next to a merge are meant
    to override the merged ones."""
    first: dict[tuple, tuple[str, str]] = {}
    for key, _ in node.value:
        if not isinstance(key, ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
            continue
        at = f"line {key.start_mark.line + 1}, column {key.start_mark.column + 1}"
        ident = (key.tag, loader.construct_object(key) if key.tag in _VALUE_TAGS else key.value)
        if ident in first:
            where, text = first[ident]
            same = (f"the key {excerpt(key.value, 60)} is given twice in one mapping" if text == key.value else
                    f"the keys {excerpt(text, 60)} and {excerpt(key.value, 60)} are one key to YAML (both read as "
                    f"{_as_read(ident[1])}), given in one mapping")
            raise InputError(f"{same}, at {where} and at {at} (the second would silently replace the first); "
                             "keep one")
        first[ident] = (at, key.value)


def load_yaml(text: str, max_nodes: int = MAX_YAML_NODES, max_depth: int = MAX_YAML_DEPTH) -> Any:
    """One YAML document as Python values (safe tags only), within the node and depth limits.

    Raises :class:`InputError` "not valid YAML at line L, column C: problem" for any YAML
    problem or exceeded limit (a scalar PyYAML cannot convert, such as an integer of 5000
    digits, included).
    """
    try:  # the reader checks every character as the loader is made (a control character fails there)
        loader = _BoundedLoader(text, max_nodes, max_depth)
    except yaml.YAMLError as exc:
        raise InputError(_yaml_problem(exc, text)) from None
    try:
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        raise InputError(_yaml_problem(exc, text)) from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. int('9' * 5000)
        raise InputError(f"not valid YAML: {_bounded(str(exc), 300)}") from None
    finally:
        loader.dispose()


def _yaml_problem(exc: yaml.YAMLError, text: str) -> str:
    """"not valid YAML at line L, column C: problem" for a parser's error or a reader's (an
    unacceptable character, which PyYAML places by its offset in the text)."""
    if isinstance(exc, yaml.reader.ReaderError):
        line = text.count("\n", 0, exc.position) + 1
        column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        return (f"not valid YAML at line {line}, column {column}: the control character #x{ord(char):04x} is not "
                f"allowed ({_bounded(str(exc.reason), 100)}); YAML takes printable characters, tabs and newlines")
    mark = getattr(exc, "problem_mark", None)
    at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    if context and getattr(exc, "problem", None):
        problem = f"{context}, {problem}"
    return f"not valid YAML{at}: {_bounded(problem, 300)}"


def printable_name(name: str | None) -> str | None:
    """``name`` as it is, or ValueError when it holds a control character (ESC, tab, newline,
    ...): a scenario's or a study's name is printed to the terminal and names its files."""
    if name is not None and any(unicodedata.category(ch) == "Cc" for ch in name):
        raise ValueError("a name is printed and names files: control characters (ESC, tab, newline, ...) "
                         "are not allowed in it")
    return name


def non_text_key(key: Any) -> str:
    """Why a mapping key that YAML did not read as text is not a name, for an error message:
    ``timing: {yes: 1}`` has the key True (YAML 1.1's booleans), ``{3: 1}`` the number 3."""
    import datetime

    if isinstance(key, bool):
        read = (f"the boolean {str(key).lower()} (YAML reads an unquoted yes, no, on, off, true or false as a "
                "boolean)")
    elif key is None:
        read = "null (an unquoted null or ~, or a key left empty)"
    elif isinstance(key, (int, float)):
        read = f"the number {excerpt(key, 40)}"
    elif isinstance(key, (datetime.date, datetime.datetime)):
        read = f"the date {key.isoformat()}"
    else:
        read = f"{type(key).__name__} {excerpt(key, 40)}"
    return f"a key that YAML read as {read}, not as a name"


def printable_text(text: str) -> str:
    """``text`` as it is, or ValueError when it holds a control character other than a newline
    or a tab (ESC, carriage return, NUL, ...): a scenario's description may run over lines,
    and it is printed and recorded (an ESC sequence would recolour or rewrite the terminal)."""
    for i, ch in enumerate(text):
        if ch not in "\n\t" and unicodedata.category(ch) == "Cc":
            raise ValueError(f"control characters other than newline and tab are not allowed in it (it is printed "
                             f"and recorded): #x{ord(ch):04x} at character {i + 1}")
    return text


def _bounded(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxstring = 60
_REPR.maxother = 60
_REPR.maxlong = 40


def excerpt(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to at most ``limit`` characters, never expanding more than a few
    levels and entries of a container (an aliased structure is never walked whole)."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a repr that fails is not worth an error of its own
        text = f"<{type(value).__name__}>"
    return _bounded(text, limit)
