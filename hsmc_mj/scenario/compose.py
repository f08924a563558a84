"""Composing a scenario's raw mapping before it is validated (:mod:`.schema`): a file's
``extends:`` chain read and deep-merged (mappings merge key by key, lists and values replace; a
variant's ``expect:`` replaces the base's whole block), kept while none of its files changed,
and ``--set key.path=value`` overrides applied to it; an error is attributed to the ``--set``
assignment that caused it. Reading is bounded (:mod:`hsmc_mj.base.safe_input`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..base.safe_input import MAX_YAML_BYTES, InputError, excerpt, load_yaml, non_text_key, read_text
from ..errors import ScenarioError

__all__ = ["read_scenario_yaml", "apply_override", "attribute_to_override", "MAX_EXTENDS", "MAX_KEY_PARTS"]


def _deep_merge(base: dict, over: dict) -> dict:
    """Mappings merge key by key; a mapping whose ``type`` changes (another controller or
    disturbance kind) replaces the base's, since the base's keys belong to the other kind."""
    if "type" in over and "type" in base and over["type"] != base["type"]:
        return dict(over)
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


#: ``extends:`` chains longer than this are refused (the shipped ones have one level).
MAX_EXTENDS = 16
#: dotted parts of a ``--set`` key path (the deepest schema key has 5)
MAX_KEY_PARTS = 32


#: _read_yaml's mappings by file: (the files read and their stat signatures, the mapping)
_read_cache: dict[Path, tuple[list[tuple[Path, tuple]], dict]] = {}


def _signature(path: Path) -> tuple | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size, st.st_ino, st.st_dev)


def read_scenario_yaml(path: Path) -> dict:
    """:func:`_read_yaml`, kept while none of the files it read changed (their mtime, size and
    inode): a study builds thousands of runs from one base file, and reading it (YAML, its
    ``extends`` chain) cost more than a short run's physics. A deep copy: overrides edit it."""
    import copy

    held = _read_cache.get(path)
    if held is not None and all(_signature(f) == sig for f, sig in held[0]):
        return copy.deepcopy(held[1])
    files: list[Path] = []
    raw = _read_yaml(path, files=files)
    signatures = [(f, _signature(f)) for f in files]
    if all(sig is not None for _, sig in signatures):
        if len(_read_cache) > 64:
            _read_cache.clear()
        _read_cache[path] = (signatures, copy.deepcopy(raw))
    return raw


def _read_yaml(path: Path, chain: tuple[Path, ...] = (), files: list[Path] | None = None) -> dict:
    """The raw mapping of a scenario file with its ``extends:`` chain merged in.

    Reading is bounded (:mod:`hsmc_mj.base.safe_input`): only a regular UTF-8 file of at most
    MAX_YAML_BYTES, aliases and nesting limited. A problem with a base names the file that
    extends it and the key ``extends``."""
    source = str(path)
    if path in chain:
        raise ScenarioError(str(chain[-1]), "extends", "circular extends: " + " -> ".join(map(str, chain + (path,))))
    if len(chain) > MAX_EXTENDS:
        raise ScenarioError(str(chain[-1]), "extends", f"the extends chain is longer than {MAX_EXTENDS} files "
                            f"(from {chain[0]})")
    if files is not None:
        files.append(path)
    try:
        text = read_text(path)
    except InputError as exc:
        if chain:
            raise ScenarioError(str(chain[-1]), "extends", f"the base scenario {path} {exc}") from None
        raise ScenarioError(source, None, f"the scenario file {exc}" if "exist" not in str(exc)
                            else f"scenario file {path} {exc}") from None
    try:
        raw = load_yaml(text)
    except InputError as exc:
        raise ScenarioError(source, None, str(exc)) from None
    if raw is None:
        raise ScenarioError(source, None, "empty scenario: the file holds no keys (write {} for a scenario "
                            "of all defaults)")
    if not isinstance(raw, dict):
        raise ScenarioError(source, None, f"expected a mapping of scenario keys, got {type(raw).__name__} "
                            f"{excerpt(raw, 60)}")
    bad_keys = [k for k in raw if not isinstance(k, str)]
    if bad_keys:
        raise ScenarioError(source, None, f"a scenario key must be a name (text): the top level has "
                            f"{non_text_key(bad_keys[0])}; quote the key to write the word")
    parent = raw.get("extends")
    if parent is not None:
        if not isinstance(parent, str) or not parent.strip():
            raise ScenarioError(source, "extends", f"expected the path of a base scenario file, got {excerpt(parent, 60)}")
        if "\x00" in parent:
            raise ScenarioError(source, "extends", "the path holds a NUL character")
        base = _read_yaml((path.parent / parent).resolve(), chain + (path,), files)
        base.pop("name", None)
        base.pop("description", None)
        if "expect" in raw:  # a variant states its own expectations; they never mix with the base's
            base.pop("expect", None)
        raw = _deep_merge(base, {k: v for k, v in raw.items() if k != "extends"})
    return raw


def parse_override(assignment: str) -> tuple[str, Any]:
    """``key.path=value`` as (key path, value read as YAML); ScenarioError naming ``--set``
    and the assignment where it is not one."""
    key, sep, text = assignment.partition("=")
    key = key.strip()
    where = f"--set {excerpt(assignment, 120)[1:-1]}"
    if not sep or not key:
        raise ScenarioError(where, None, "expected key.path=value")
    parts = key.split(".")
    if len(parts) > MAX_KEY_PARTS or any(not p.strip() for p in parts):
        raise ScenarioError(where, None, f"expected a key path of at most {MAX_KEY_PARTS} dotted names, "
                            "none empty (e.g. timing.duration)")
    if parts[0].strip() == "extends":  # read before any --set applies: an override would be ignored
        raise ScenarioError(where, "extends", "extends cannot be overridden: the base scenario is read from "
                            "the file before --set applies; edit the file's extends:, or give the base's "
                            "keys with --set")
    try:
        value = load_yaml(text) if text.strip() else None
    except InputError as exc:
        if len(text) > MAX_YAML_BYTES or any(w in str(exc) for w in ("expands to", "deeper than", "recursive", "given twice")):
            raise ScenarioError(where, key, f"the value is {exc}") from None
        value = text
    return key, value


def apply_override(raw: dict, assignment: str, source: str) -> None:
    """Apply ``key.path=value`` (value read as YAML, :func:`parse_override`) to the raw
    scenario mapping in place.

    Errors name ``--set`` and the assignment (not the scenario file: the file is fine)."""
    key, value = parse_override(assignment)
    where = f"--set {excerpt(assignment, 120)[1:-1]}"
    parts = key.split(".")
    node: Any = raw
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(where, key, f"{'.'.join(parts[:i]) or 'the scenario'} has "
                                    f"{len(node)} entries; {excerpt(part, 40)} is not an index into it")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
            continue
        if not isinstance(node, dict):
            raise ScenarioError(where, key, f"{'.'.join(parts[:i])} is a value, not a mapping")
        if last:
            node[part] = value
        else:
            if not isinstance(node.get(part), (dict, list)):
                node[part] = {}
            node = node[part]


def _from_override(key: str | None, overrides: list[str]) -> str | None:
    """The ``--set`` assignment that an error at ``key`` comes from, if any: the one whose key
    path is the error's, inside it, or holds it (``controller.type=pid`` for ``controller``)."""
    if not key:
        return None
    for assignment in reversed(overrides):
        set_key = assignment.partition("=")[0].strip()
        if not set_key:
            continue
        if key == set_key or key.startswith(set_key + ".") or set_key.startswith(key + "."):
            return assignment
    return None


def attribute_to_override(exc: ScenarioError, overrides: list[str] | None) -> ScenarioError:
    """``exc`` re-sourced to the ``--set`` assignment that caused it (the file stays named in
    the message), or ``exc`` itself when the scenario file is at fault."""
    assignment = _from_override(exc.key, list(overrides or []))
    if assignment is None or exc.source.startswith("--set"):
        return exc
    return type(exc)(f"--set {excerpt(assignment, 120)[1:-1]} (on {exc.source})", exc.key, exc.detail)
