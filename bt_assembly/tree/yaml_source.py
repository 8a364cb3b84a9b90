"""Read YAML into plain Python values while remembering where each value came from.

The loader composes the YAML node graph with PyYAML's *safe* loader (no tag can construct a
Python object) and converts it to dicts, lists and scalars. Beside the data it keeps the line
and column of every value and every mapping key, addressed by its path (a tuple of keys and
list indices), so that the validator can point at the exact spot of a problem. Problems that
plain ``yaml.safe_load`` hides, such as duplicate keys, are reported here.
"""

from __future__ import annotations

import datetime
import re
from dataclasses import dataclass, field
from typing import Any

import yaml

from ..errors import Diagnostic, TreeError
from ..files import MAX_TREE_BYTES

Path = tuple[str | int, ...]

#: Upper bound on the values one file may expand to (anchors and aliases included), so a
#: "billion laughs" file fails with a clear message instead of exhausting memory.
MAX_VALUES = 200_000
#: Upper bound on nesting depth of mappings and lists.
MAX_DEPTH = 200
#: Upper bound on the size of a tree file (a 200-node tree is about 10 kB; PyYAML composes
#: about 100 kB/s of dense values, so this bounds the time spent on a hostile file): the one
#: limit :data:`bt_assembly.files.MAX_TREE_BYTES`, in bytes when the file is read and in
#: characters for text handed to :func:`parse_yaml`.
MAX_BYTES = MAX_TREE_BYTES

_SAFE_SCALAR_TAGS = {
    "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
    "tag:yaml.org,2002:timestamp",
}
_COLLECTION_TAGS = {"tag:yaml.org,2002:seq", "tag:yaml.org,2002:map"}
#: The line breaks YAML (and PyYAML's marks) count.
_LINE_BREAK = re.compile("\r\n|[\r\n\x85\u2028\u2029]")


@dataclass
class YamlDocument:
    """Plain data parsed from one YAML file, with the position of every value.

    Attributes:
        file: the file name used in messages.
        data: the document as dicts, lists, str, int, float, bool and None.
        value_marks: path -> (line, column), 1-based, where the value starts.
        key_marks: path -> (line, column) of the mapping key that holds the value.
        problems: non-fatal problems found while reading (duplicate keys, unsafe tags), which
            the validator reports together with its own.
    """

    file: str
    data: Any
    value_marks: dict[Path, tuple[int, int]] = field(default_factory=dict)
    key_marks: dict[Path, tuple[int, int]] = field(default_factory=dict)
    problems: list[Diagnostic] = field(default_factory=list)

    def mark(self, path: Path, *, key: bool = False) -> tuple[int, int]:
        """Position of ``path`` (its key when ``key`` is set), or of its nearest ancestor."""
        table = self.key_marks if key else self.value_marks
        probe = tuple(path)
        while probe:
            if probe in table:
                return table[probe]
            if probe in self.value_marks:
                return self.value_marks[probe]
            probe = probe[:-1]
        return self.value_marks.get((), (1, 1))

    def diagnostic(self, path: Path, message: str, *, key: bool = False) -> Diagnostic:
        """A :class:`Diagnostic` located at ``path``."""
        line, column = self.mark(path, key=key)
        return Diagnostic(self.file, line, column, message)


def _position(mark: yaml.Mark | None) -> tuple[int, int]:
    return (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)


#: PyYAML's problems, as a tree author would put them (first match wins), by a fragment of the
#: problem's text: most syntax errors in a hand-written tree are indentation and quoting.
_EXPLAINED = (
    ("expected <block end>", "this line's indentation matches no block above it (a list item or "
     "key indented differently from its siblings?)"),
    ("did not find expected key", "this line's indentation matches no block above it (a key "
     "indented differently from its siblings?)"),
    ("did not find expected '-' indicator", "a list item indented differently from the items "
     "before it"),
    ("mapping values are not allowed here", "a ':' where no key can start (a value holding "
     "': ' that needs quotes, or a key on the line of another's value?)"),
    ("could not find expected ':'", "a line without ':' inside a mapping (a key missing its "
     "':'?)"),
    ("found character '\\t'", "a tab: YAML indents with spaces only"),
    ("found unexpected end of stream", "the file ends inside an unclosed quote or bracket"),
    ("expected ',' or ']'", "an unclosed '[', a missing ',' between items, or a value holding "
     "': ' that needs quotes"),
    ("expected ',' or '}'", "an unclosed '{', a missing ',' between entries, or a value "
     "holding ': ' that needs quotes"),
)


def _explained(error: yaml.MarkedYAMLError) -> str:
    """A YAML syntax error in the tree author's words, PyYAML's own in parentheses, and where
    the block it broke began."""
    problem = error.problem or error.context or "invalid YAML"
    text = next((words for fragment, words in _EXPLAINED if fragment in problem), None)
    opened = ""
    if error.context_mark is not None and error.problem_mark is not None \
            and error.context_mark.line != error.problem_mark.line and error.context:
        block = error.context
        for prefix in ("while ", "parsing ", "scanning ", "a "):
            block = block.removeprefix(prefix)
        opened = f"; the {block} began at line {error.context_mark.line + 1}"
    return f"{text} (YAML: {problem}{opened})" if text else f"{problem}{opened}"


class _Converter:
    """Turns a composed YAML node graph into plain data, collecting problems as it goes."""

    def __init__(self, file: str):
        self.file = file
        self.constructor = yaml.SafeLoader("")
        self.diagnostics: list[Diagnostic] = []
        self.document = YamlDocument(file=file, data=None)
        self.count = 0
        self.merged_counts: dict[int, int] = {}

    def problem(self, node: yaml.Node, message: str) -> None:
        line, column = _position(node.start_mark)
        self.diagnostics.append(Diagnostic(self.file, line, column, message))

    def convert(self, node: yaml.Node, path: Path, depth: int) -> Any:
        self.count += 1
        if self.count > MAX_VALUES:
            raise _TooLarge(node)
        if depth > MAX_DEPTH:
            raise _TooDeep(node)
        self.document.value_marks[path] = _position(node.start_mark)
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node)
        collection = isinstance(node, yaml.SequenceNode | yaml.MappingNode)
        if collection and node.tag not in _COLLECTION_TAGS:
            self.problem(node, f"unsupported YAML tag '{node.tag}'")
            return None
        if isinstance(node, yaml.SequenceNode):
            return [self.convert(item, (*path, i), depth + 1) for i, item in enumerate(node.value)]
        if isinstance(node, yaml.MappingNode):
            return self.mapping(node, path, depth)
        self.problem(node, f"unsupported YAML node {type(node).__name__}")
        return None

    def scalar(self, node: yaml.ScalarNode) -> Any:
        if node.tag not in _SAFE_SCALAR_TAGS:
            self.problem(node, f"unsupported YAML tag '{node.tag}'")
            return None
        try:
            value = self.constructor.construct_object(node, deep=True)
        except Exception as error:  # PyYAML's constructors raise many types on bad tagged values
            reason = getattr(error, "problem", None) or str(error) or type(error).__name__
            self.problem(node, f"invalid value {node.value!r} for tag '{node.tag}': {reason}")
            return None
        if isinstance(value, datetime.date):
            return node.value  # dates stay text: the format is JSON-compatible
        return value

    def mapping(self, node: yaml.MappingNode, path: Path, depth: int) -> dict[str, Any]:
        if id(node) not in self.merged_counts:  # an aliased node is flattened only once
            explicit = sum(1 for key, _ in node.value if key.tag != "tag:yaml.org,2002:merge")
            try:
                self.constructor.flatten_mapping(node)  # resolves YAML merge keys (<<)
            except yaml.MarkedYAMLError as error:
                self.problem(node, f"invalid merge key: {error.problem or error.context}")
            self.merged_counts[id(node)] = len(node.value) - explicit
        # flatten_mapping puts the merged pairs first; explicit keys override them (YAML 1.1)
        merged_count = self.merged_counts[id(node)]
        result: dict[str, Any] = {}
        first_seen: dict[str, tuple[int, int]] = {}
        merged_keys: set[str] = set()
        for index, (key_node, value_node) in enumerate(node.value):
            from_merge = index < merged_count
            if (isinstance(key_node, yaml.ScalarNode) and key_node.value in merged_keys
                    and (from_merge or key_node.value not in first_seen)):
                if from_merge:
                    continue  # an earlier merged mapping wins over a later one
                merged_keys.discard(key_node.value)
                result.pop(key_node.value, None)
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag != "tag:yaml.org,2002:str":
                shown = key_node.value if isinstance(key_node, yaml.ScalarNode) else "a collection"
                self.problem(key_node, f"mapping keys must be strings, got {shown!r}")
                continue
            key = key_node.value
            where = _position(key_node.start_mark)
            if key in first_seen:
                line, _ = first_seen[key]
                what = "subtree name" if path == ("subtrees",) else "key"
                self.problem(key_node, f"duplicate {what} '{key}' (first defined at line {line})")
                continue
            if from_merge:
                merged_keys.add(key)
            else:
                first_seen[key] = where
            self.document.key_marks[(*path, key)] = where
            result[key] = self.convert(value_node, (*path, key), depth + 1)
        return result


class _TooLarge(Exception):
    def __init__(self, node: yaml.Node):
        self.node = node


class _TooDeep(Exception):
    def __init__(self, node: yaml.Node):
        self.node = node


def parse_yaml(text: str, file: str) -> YamlDocument:
    """Parse one YAML document into a :class:`YamlDocument`.

    Args:
        text: the YAML source.
        file: the name used in messages.

    Problems that still leave usable data (duplicate keys, non-string keys, unsafe tags) are
    returned in :attr:`YamlDocument.problems` so they are reported with the validator's.

    Raises:
        TreeError: on syntax errors, or a document too large or too deep.
    """
    if len(text) > MAX_BYTES:
        raise TreeError([Diagnostic(file, 1, 1, f"file is larger than {MAX_BYTES} bytes")])
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as error:
        line, column = _position(error.problem_mark or error.context_mark)
        raise TreeError([Diagnostic(file, line, column,
                                    f"YAML syntax error: {_explained(error)}")]) from None
    except yaml.reader.ReaderError as error:
        # the reader knows a character offset, not a line: count the lines before it
        breaks = list(_LINE_BREAK.finditer(text, 0, error.position))
        line = len(breaks) + 1
        column = error.position - (breaks[-1].end() if breaks else 0) + 1
        code = error.character if isinstance(error.character, int) else ord(error.character)
        raise TreeError([Diagnostic(file, line, column, f"YAML error: unacceptable character "
                                    f"#x{code:04x}: {error.reason}")]) from None
    except yaml.YAMLError as error:
        message = str(error).splitlines()[0] if str(error) else "invalid YAML"
        raise TreeError([Diagnostic(file, 1, 1, f"YAML error: {message}")]) from None
    except RecursionError:
        raise TreeError([Diagnostic(file, 1, 1, "YAML nesting is too deep")]) from None
    converter = _Converter(file)
    if node is None:
        converter.document.value_marks[()] = (1, 1)
        return converter.document
    try:
        converter.document.data = converter.convert(node, (), 0)
    except _TooLarge as error:
        line, column = _position(error.node.start_mark)
        raise TreeError(
            [Diagnostic(file, line, column, f"document expands to more than {MAX_VALUES} values")]
        ) from None
    except _TooDeep as error:
        line, column = _position(error.node.start_mark)
        raise TreeError(
            [Diagnostic(file, line, column, f"nesting deeper than {MAX_DEPTH} levels")]
        ) from None
    converter.document.problems = converter.diagnostics
    return converter.document
