"""The records file of a campaign: ``episodes.jsonl``, its schema, identity and quarantine.

A campaign (:mod:`bt_assembly.campaign`) appends one :class:`~bt_assembly.episode.EpisodeResult`
per line after a header line; this module is what makes that file safe to resume from after a
kill, hours into a run, and separate from running the episodes:

- the identity (:func:`identity`, compared on :data:`IDENTITY`): SHA-256 of the tree file,
  every included file, the expanded tree, the fault matrix, the plugins' versions and every
  weights or scene file the tree loads (:data:`FILE_PARAMS`); another campaign's folder is
  refused unless ``--overwrite``;
- the record schema (:func:`record_problem`): a line is a record when it has exactly the
  :class:`~bt_assembly.episode.EpisodeResult` fields, each of its annotated type;
- reading and quarantine (:func:`read_done`): the valid records of a previous run kept byte
  for byte; any other line (torn by a kill, garbage, another schema, a second record of a
  seed) moved, bytes and reason, to ``episodes.rejected.jsonl`` (:func:`rejected_path`) and
  its seed run again; the file rewritten only atomically
  (:func:`bt_assembly.records.atomic_write`).
"""

from __future__ import annotations

import base64
import functools
import hashlib
import json
import types
import typing
from collections.abc import Callable
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from .episode import EpisodeResult
from .errors import UsageError, one_line
from .files import (
    MAX_CAMPAIGN_RECORDS_BYTES,
    MAX_TENSOR_WEIGHTS_BYTES,
    MAX_TREE_BYTES,
    read_bounded,
)
from .records import append_lines, atomic_write

#: The records' format: version 2 added the identity of included files, the expanded tree,
#: the plugins and the weights files to the header (a folder of version 1 is refused).
FORMAT = "bt-assembly-campaign/2"
EPISODES_FILE = "episodes.jsonl"
#: Lines of ``episodes.jsonl`` that were not valid records, kept (never deleted).
REJECTED_FILE = "episodes.rejected.jsonl"

#: Header keys that must match for a folder's records to resume: key -> what it names in
#: the refusal's message.
IDENTITY = {
    "format": "record format", "tree_sha256": "tree file", "includes_sha256": "included files",
    "expanded_tree_sha256": "expanded tree", "seed": "first seed",
    "push_target_m": "push target", "faults_sha256": "fault matrix",
    "scenario": "fault scenario", "randomization": "randomization", "plugins": "plugin versions",
    "weights_sha256": "weights files",
}
#: The parameters, anywhere in a plugin's or a node's parameters, that name a file an
#: episode loads (hashed into the campaign's identity).
FILE_PARAMS = ("weights", "scene_file")


def identity(tree: str, faults: str | None, registry: Any) -> dict[str, Any]:
    """The hashes of a campaign's header (:meth:`bt_assembly.campaign.Campaign.header`):
    ``tree_sha256``, ``includes_sha256`` (each included file, in the order read),
    ``expanded_tree_sha256`` (a canonical dump of the loaded tree, defaults filled in),
    ``faults_sha256``, ``plugins`` (distributions and versions), ``weights_sha256`` and
    ``weights_files`` (every weights or scene file the tree's plugins load, ``weights:
    shipped...`` and the vision plugin's default resolved to the shipped files, with their
    metadata files).

    Raises:
        TreeError: the tree no longer loads.
        FileRefused: a tree, matrix or weights file is not a regular file or too large.
    """
    from .tree.loader import load_tree

    spec = load_tree(tree, registry)
    weights = {str(p): _sha256(p, MAX_TENSOR_WEIGHTS_BYTES, "weights file")
               for p in _weights_files(spec)}
    return {
        "tree_sha256": _sha256(tree, MAX_TREE_BYTES, "tree file"),
        "includes_sha256": [_sha256(f, MAX_TREE_BYTES, "included file")
                            for f in spec.files[1:]],
        "expanded_tree_sha256": _expanded_sha256(spec),
        "faults_sha256": (_sha256(faults, MAX_TREE_BYTES, "fault matrix")
                          if faults else None),
        "plugins": {name: f"{info.distribution} {info.version} {info.status}"
                    for name, info in sorted(registry.plugins.items())},
        "weights_sha256": sorted(weights.values()),
        "weights_files": weights,
    }


def _sha256(path: str | Path, limit: int, what: str) -> str:
    return hashlib.sha256(read_bounded(path, limit, what)).hexdigest()


def _expanded_sha256(spec: Any) -> str:
    """SHA-256 of the loaded tree's canonical JSON, without where it was read from (the file
    names and locations change with the working folder, the tree does not)."""

    def strip(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k != "location"}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    tree = {k: v for k, v in spec.to_dict().items() if k != "file"}
    text = json.dumps(strip(tree), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _weights_files(spec: Any) -> list[Path]:
    """The existing files that the tree's plugins and nodes load, from their
    :data:`FILE_PARAMS`: ``shipped`` and ``shipped:VARIANT`` resolved as the slip detectors
    resolve them (:func:`~bt_assembly.slip.detector.resolve_weights`: every shipped file of
    that name, the weights and their metadata), the vision detector's ``weights: null`` as
    its shipped weights, any other path with its metadata files beside it (``NAME.json``,
    ``NAME.meta.json``). A file that does not exist is left out (the episode reports it)."""
    from .slip.detector import SHIPPED, shipped_weights_dir
    from .vision.weights_file import DEFAULT_WEIGHTS, metadata_path

    found: list[Path] = []

    def add(path: Path) -> None:
        if path.is_file() and path not in found:
            found.append(path)

    def resolve(key: str, value: Any, name: str | None, kind: str | None) -> None:
        if key == "weights" and value is None and kind == "block_detectors":
            value = DEFAULT_WEIGHTS
        if not isinstance(value, str | Path):
            return
        if key == "weights" and isinstance(value, str) and (
                value == SHIPPED or value.startswith(SHIPPED + ":")):
            variant = value.partition(":")[2]
            stem = f"{name}{'_' + variant if variant else ''}"
            folder = shipped_weights_dir()
            if folder.is_dir():
                for path in sorted(folder.iterdir()):
                    if path.name.split(".")[0] == stem:
                        add(path)
            return
        path = Path(value)
        add(path)
        if key == "weights":
            add(metadata_path(path))
            add(path.with_name(path.name.split(".")[0] + ".meta.json"))

    def visit(value: Any, name: str | None, kind: str | None) -> None:
        if isinstance(value, dict):
            if isinstance(value.get("name"), str):  # an ensemble member: {name, params}
                name = value["name"]
            for key, item in value.items():
                if key in FILE_PARAMS:
                    resolve(key, item, name, kind)
                else:
                    visit(item, name, kind)
        elif isinstance(value, list | tuple):
            for item in value:
                visit(item, name, kind)

    choices = [c for group in spec.plugins.values() for c in group]
    for choice in [*choices, *([spec.scene] if spec.scene else []), *spec.faults]:
        visit(choice.params, choice.name, choice.kind)
    for node in spec.nodes():
        visit(node.params, node.type, "nodes")
    return found


_SAFETY = ("succeeded", "failed_safe", "failed_unsafe")
_OUTCOMES = ("SUCCESS", "FAILURE", "TICK_LIMIT", "CRASH")


def _matches(value: Any, kind: Any) -> bool:
    """Whether a JSON value has the type ``kind`` (an :class:`EpisodeResult` annotation)."""
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, k) for k in typing.get_args(kind))
    if origin is list:
        (item,) = typing.get_args(kind)
        return isinstance(value, list) and all(_matches(v, item) for v in value)
    if origin is dict:
        key, item = typing.get_args(kind)
        return isinstance(value, dict) and all(_matches(k, key) and _matches(v, item)
                                               for k, v in value.items())
    if kind is type(None):
        return value is None
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, kind)


def record_problem(entry: Any, first_seed: int = 0) -> str | None:
    """Why ``entry`` (one parsed line of ``episodes.jsonl``) is not an episode's record, or
    None when it is one: a JSON object with every :class:`EpisodeResult` field that has no
    default, no other key, each of its annotated type, a known ``outcome`` and ``safety``,
    and a seed of the campaign (at least ``first_seed``)."""
    if not isinstance(entry, dict):
        return f"not a JSON object ({type(entry).__name__})"
    hints = _episode_fields()
    for name in fields(EpisodeResult):
        if name.name not in entry and name.default is MISSING and \
                name.default_factory is MISSING:
            return f"no '{name.name}'"
    for key, value in entry.items():
        if key not in hints:
            return f"unknown key {json.dumps(key)[:60]}"
        if not _matches(value, hints[key]):
            return f"'{key}' is not {_type_name(hints[key])}"
    if entry["seed"] < first_seed:
        return f"seed {entry['seed']} is before this campaign's first seed {first_seed}"
    if entry["outcome"] not in _OUTCOMES:
        return f"unknown outcome {json.dumps(entry['outcome'])[:40]}"
    if "safety" in entry and entry["safety"] not in _SAFETY:
        return f"unknown safety {json.dumps(entry['safety'])[:40]}"
    return None


@functools.cache
def _episode_fields() -> dict[str, Any]:
    return typing.get_type_hints(EpisodeResult)


def _type_name(kind: Any) -> str:
    return str(kind).replace("typing.", "").replace("<class '", "").replace("'>", "")


def _parse_line(raw: bytes) -> tuple[Any, str | None]:
    """A line of ``episodes.jsonl`` parsed, or why it cannot be (not UTF-8, not JSON, a
    number too long for Python, nested too deep)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None, "not UTF-8 text"
    try:
        return json.loads(text), None
    except RecursionError:
        return None, "nested too deep"
    except ValueError as error:  # JSONDecodeError, or an integer of over 4300 digits
        return None, f"not JSON ({one_line(str(error))[:80]})"


def rejected_path(path: Path) -> Path:
    """Where the unreadable lines of the records file ``path`` are kept."""
    return path.with_name(REJECTED_FILE)


def read_done(path: Path, header: dict[str, Any], overwrite: bool,
               warn: Callable[[str], None]) -> list[dict[str, Any]]:
    """Every record of a previous run of the same campaign in ``path`` (all of them, also
    those outside this run's seeds), after checking the folder holds the same campaign.

    A line that is not a valid record (torn by a kill, binary, another schema, a second
    record of a seed) is moved to :func:`rejected_path` with its line number, the reason and
    its exact bytes (base64), with one warning line; its seed runs again. The file is then
    rewritten atomically (:func:`~bt_assembly.records.atomic_write`) without those lines and
    with this run's header; the records kept are copied byte for byte.

    Raises:
        UsageError: ``path`` holds another campaign (the message names what differs), or it
            cannot be read (not a regular file, larger than
            :data:`~bt_assembly.files.MAX_CAMPAIGN_RECORDS_BYTES`).
    """
    fresh = not path.exists() or overwrite
    data = b"" if fresh else read_bounded(path, MAX_CAMPAIGN_RECORDS_BYTES, "campaign records")
    if not data.strip():  # new, emptied by --overwrite, or empty: nothing to keep
        atomic_write(path, json.dumps(header) + "\n")
        return []
    lines = data.split(b"\n")
    old, _ = _parse_line(lines[0])
    if not isinstance(old, dict):
        raise UsageError(f"{path}: holds another campaign (its first line is not a campaign "
                         f"header); use another --out or --overwrite")
    if old.get("format") != header["format"]:
        raise UsageError(f"{path}: holds another campaign (records format "
                         f"{json.dumps(old.get('format'))[:60]}; this version writes "
                         f"{FORMAT}); use another --out or --overwrite")
    differ = [label for key, label in IDENTITY.items() if old.get(key) != header[key]]
    if differ:
        raise UsageError(f"{path}: holds another campaign ({', '.join(differ)} differ); "
                         f"use another --out or --overwrite")
    kept: list[bytes] = []
    done: dict[int, tuple[int, dict[str, Any]]] = {}
    rejected: list[tuple[int, bytes, str]] = []
    for number, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue  # the end of the file, or a blank line: nothing to keep
        entry, problem = _parse_line(raw)
        if problem is None:
            problem = record_problem(entry, header["seed"])
        if problem is None and entry["seed"] in done:
            problem = f"a second record of seed {entry['seed']} (line {done[entry['seed']][0]} " \
                      f"is kept)"
        if problem is not None:
            rejected.append((number, raw, problem))
            continue
        done[entry["seed"]] = (number, entry)
        kept.append(raw)
    if rejected:
        quarantine = rejected_path(path)
        append_lines(quarantine, (json.dumps({
            "file": path.name, "line": number, "reason": problem,
            "bytes_base64": base64.b64encode(raw).decode("ascii")}) for number, raw, problem
            in rejected))
        number, _, problem = rejected[0]
        more = f" and {len(rejected) - 1} more" if len(rejected) > 1 else ""
        warn(one_line(f"{path}:{number}: unreadable record ({problem}){more}, moved to "
                      f"{quarantine}; its seed runs again"))
    covered = max((seed for seed in done), default=header["seed"]) - header["seed"] + 1
    header = {**header, "episodes": max(header["episodes"], covered)}
    rewritten = b"".join(x + b"\n" for x in [json.dumps(header).encode("utf-8"), *kept])
    if rewritten != data:
        atomic_write(path, rewritten)
    return [entry for _, entry in done.values()]
