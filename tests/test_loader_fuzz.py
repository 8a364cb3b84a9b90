"""Property-based tests of the tree loader: whatever the input, it returns a spec or raises
:class:`~bt_assembly.errors.TreeError` with located diagnostics, and nothing else.

Three sources of input: valid trees mutated as data and dumped back to YAML, valid tree text
mutated character by character, and hand-made pathological files (deep nesting, alias bombs,
very large or empty files). Every run is derandomized, so CI sees the same inputs each time.

The bugs these tests found are kept at the end as regressions, each with its minimal input. A
bug found and not yet fixed belongs there as a strict ``xfail`` (an XPASS then means fixed:
drop the marker); the generators must not steer around it.
"""

from __future__ import annotations

import contextlib
import copy
import json
import re
import signal
import textwrap
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bt_assembly import load_registry, load_tree, load_tree_text
from bt_assembly.errors import TreeError
from bt_assembly.tree.loader import TOP_LEVEL_KEYS
from bt_assembly.tree.spec import TreeSpec
from bt_assembly.tree.yaml_source import MAX_BYTES

REPO = Path(__file__).resolve().parents[1]
REGISTRY = load_registry("builtin")
CATALOGUE = REGISTRY.catalogue

#: A few hundred examples per property by default; the slow test runs ten thousand.
FAST = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# -- seeds: valid trees ----------------------------------------------------------------------------

LIBRARY = """\
version: 1
blackboard: {lib_count: 1}
subtrees:
  recover: {log: {message: "recovering {lib_count}", level: warning}}
root: {success_is_failure: {child: success}}
"""

SMALL_TREES = {
    "minimal": "version: 1\nroot: success\n",
    "decorators": """\
        version: 1
        name: decorators
        description: every decorator once
        tick_period_s: 0.1
        scene: none
        blackboard: {grasp_ok: true, limit: 3}
        plugins:
          observers: [{name: jsonl, params: {path: runs/fuzz.jsonl}}]
        root:
          parallel:
            policy: success_on_selected
            synchronise: false
            selected: [main, 1]
            children:
              - retry:
                  name: main
                  num_failures: 2
                  child: {timeout: {seconds: 1.0, child: {wait: {ticks: 3}}}}
              - eternal_guard:
                  condition: {check_blackboard: {key: grasp_ok, op: truthy}}
                  child:
                    one_shot:
                      policy: on_successful_completion
                      child: {scripted: {script: "failure,success"}}
              - repeat: {num_success: 2, child: {inverter: {child: failure}}}
              - running_is_success: {child: running}
              - failure_is_running: {child: {failure_is_success: {child: failure}}}
              - success_is_running: {child: {success_is_failure: {child: success}}}
              - running_is_failure: {child: {check_blackboard: {key: limit, op: "<", value: 5}}}
        """,
    "subtrees_and_includes": """\
        version: 1
        blackboard: {grip: gentle, firm: firm}
        subtrees:
          guard: {check_blackboard: {key: grip, op: "==", value: firm}}
          firm_up: {set_blackboard: {key: grip, value: "{firm}"}}
        root:
          selector:
            memory: false
            children:
              - subtree: guard
              - sequence:
                  memory: true
                  children: [{subtree: firm_up}, {subtree: {ref: guard, name: again}}]
              - include: {file: lib.yaml, subtree: recover, name: lib_recover}
              - include: lib.yaml
              - log: {message: "grip {grip}, {lib_count} recoveries", level: error}
        """,
    "blackboard_traffic": """\
        version: 1
        root:
          sequence:
            memory: true
            children:
              - set_blackboard: {key: count, value: 0}
              - set_blackboard: {key: ns/flag, value: [1, 2.5, "x", null, {a: b}]}
              - wait: {seconds: "{count}"}
              - check_blackboard: {key: ns/flag, op: exists}
              - parallel: {policy: success_on_one, children: [running, success]}
        """,
    "anchors_and_merges": """\
        version: 1
        blackboard: {grip: gentle, limits: &limits {low: 1, high: 5}, copy: *limits}
        subtrees:
          base: {sequence: &base {memory: true, children: [success]}}
          fast: {sequence: {<<: *base, memory: false, name: fast}}
          guard: &guard {check_blackboard: {key: grip, op: exists}}
        root:
          selector:
            memory: true
            children:
              - sequence: {<<: [*base], name: merged}
              - *guard
              - subtree: fast
              - {retry: {<<: {num_failures: 2}, child: *guard}}
        """,
}
TEXT_SEEDS = [(REPO / "trees" / "demo.yaml").read_text(encoding="utf-8"),
              *(textwrap.dedent(text) for text in SMALL_TREES.values())]
DATA_SEEDS = [yaml.safe_load(text) for text in TEXT_SEEDS]


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory) -> Path:
    """The directory includes are resolved in: ``lib.yaml`` and nothing else."""
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "lib.yaml").write_text(LIBRARY, encoding="utf-8")
    return folder


def test_seeds_are_valid(sandbox):
    for text in TEXT_SEEDS:
        spec = load_tree_text(text, REGISTRY, file="fuzz.yaml", directory=sandbox)
        assert isinstance(spec, TreeSpec)


# -- the property ----------------------------------------------------------------------------------


def check(text: str, directory: Path) -> TreeSpec | None:
    """Load ``text``: a valid spec, or a TreeError whose every diagnostic is located."""
    try:
        spec = load_tree_text(text, REGISTRY, file="fuzz.yaml", directory=directory)
    except TreeError as error:
        check_error(error)
        return None
    assert isinstance(spec, TreeSpec)
    json.dumps(spec.to_dict())  # what the run log stores
    assert sum(1 for _ in spec.nodes()) >= 1
    return spec


def check_error(error: TreeError) -> None:
    assert error.diagnostics, "a TreeError without diagnostics"
    for diagnostic in error.diagnostics:
        assert isinstance(diagnostic.line, int) and diagnostic.line >= 1, diagnostic
        assert isinstance(diagnostic.column, int) and diagnostic.column >= 1, diagnostic
        assert diagnostic.message.strip(), diagnostic
    assert str(error)


# -- strategies ------------------------------------------------------------------------------------

#: Names the loader gives meaning to, so that mutations reach its semantic checks.
VOCABULARY = sorted({
    *CATALOGUE.names(), *TOP_LEVEL_KEYS, "subtree", "include", "ref", "file", "name",
    *(p.name for t in CATALOGUE for p in t.all_params()),
    "slip_detector", "vision", "observers", "jsonl", "params", "path", "none",
    "guarded_push", "recover", "guard", "firm_up", "lib.yaml", "fuzz.yaml", "../lib.yaml",
    "{grip}", "{back_off_m}", "{count}", "{nope}", "{}", "{a b}", "grip {grip} {x", "ns/flag",
    "success_on_selected", "on_completion", "==", "truthy", "running*3,success", "", " ",
})
NAMES = st.one_of(st.sampled_from(VOCABULARY), st.text(max_size=12))
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(),
    st.sampled_from([0, 1, -1, 2**63, 10**400, -(10**400), 0.0, -0.0, 1e-9, 3600]), st.floats(),
    NAMES,
)
JSON_VALUES = st.recursive(
    SCALARS,
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(NAMES, children, max_size=4)),
    max_leaves=12,
)
KEYS = st.one_of(NAMES, st.integers(-5, 5), st.booleans(), st.none())


def _paths(value: Any) -> list[tuple]:
    """Every path in ``value``, parents first (iterative: documents may be deeply nested)."""
    found, stack = [], [((), value)]
    while stack:
        prefix, item = stack.pop()
        found.append(prefix)
        if isinstance(item, dict):
            stack.extend(((*prefix, key), child) for key, child in reversed(item.items()))
        elif isinstance(item, list):
            stack.extend(((*prefix, index), child) for index, child in reversed(
                list(enumerate(item))))
    return found


def _containers(value: Any) -> list[Any]:
    """``value`` and every list and dict inside it."""
    found, stack = [], [value]
    while stack:
        item = stack.pop()
        if isinstance(item, dict | list):
            found.append(item)
            stack.extend(item.values() if isinstance(item, dict) else item)
    return found


#: Deepest document the mutations build: past the loader's MAX_DEPTH (200), but shallow
#: enough for yaml.safe_dump's recursive representer.
MAX_NESTING = 240


def _get(doc: Any, path: tuple) -> Any:
    for step in path:
        doc = doc[step]
    return doc


def _set(doc: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    _get(doc, path[:-1])[path[-1]] = value
    return doc


MUTATIONS = ("delete", "replace", "rename", "insert", "wrap", "unwrap", "nest", "vocabulary",
             "share")


def mutate(doc: Any, data: st.DataObject) -> Any:
    """Apply one random structural mutation to ``doc`` (in place where possible)."""
    # reversed: Hypothesis favours (and shrinks towards) the first choice, which would otherwise
    # be the whole document; the last leaf of the root node is a more useful default
    paths = _paths(doc)[::-1]
    path = data.draw(st.sampled_from(paths), label="path")
    value = _get(doc, path)
    parent = _get(doc, path[:-1]) if path else None
    kind = data.draw(st.sampled_from(MUTATIONS), label="mutation")
    if kind == "delete" and path:
        del parent[path[-1]]
        return doc
    if kind == "rename" and isinstance(parent, dict):
        new_key = data.draw(KEYS, label="new key")
        items = [(new_key if k == path[-1] else k, v) for k, v in parent.items()]
        parent.clear()
        parent.update(items)
        return doc
    if kind == "insert":
        target = value if isinstance(value, dict | list) else parent
        new_value = data.draw(JSON_VALUES, label="inserted")
        if isinstance(target, dict):
            target[data.draw(KEYS, label="inserted key")] = new_value
        elif isinstance(target, list):
            target.insert(data.draw(st.integers(0, len(target)), label="at"), new_value)
        return doc
    if kind == "wrap":
        wrapped = [value] if data.draw(st.booleans()) else {data.draw(NAMES): value}
        return _set(doc, path, wrapped)
    if kind == "unwrap" and isinstance(value, list | dict) and value:
        inner = value[0] if isinstance(value, list) else next(iter(value.values()))
        return _set(doc, path, copy.deepcopy(inner))
    if kind == "nest":
        room = MAX_NESTING - max(len(p) for p in paths)
        if room < 1:
            return doc
        depth = data.draw(st.integers(1, room), label="depth")
        for _ in range(depth):
            value = [value] if data.draw(st.booleans()) else {"a": value}
        return _set(doc, path, value)
    if kind == "vocabulary":
        return _set(doc, path, data.draw(st.sampled_from(VOCABULARY), label="word"))
    if kind == "share":
        # the same object twice: yaml.safe_dump writes an anchor and an alias
        source = data.draw(st.sampled_from(paths), label="shared")
        shared = _get(doc, source)
        height = max(len(p) for p in paths if p[:len(source)] == source) - len(source)
        # no cycles: the place it goes to must not lie inside it (under any of its aliases)
        inside = {id(v) for v in _containers(shared)}
        if path and id(parent) not in inside and len(path) + height <= MAX_NESTING:
            return _set(doc, path, shared)
        return doc
    return _set(doc, path, data.draw(JSON_VALUES, label="replacement"))


def mutated_data_text(data: st.DataObject) -> str:
    doc = copy.deepcopy(data.draw(st.sampled_from(DATA_SEEDS), label="seed"))
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        doc = mutate(doc, data)
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=data.draw(st.booleans()))


#: Fragments with a meaning in YAML.
YAML_TOKENS = [
    ":", ": ", "- ", "? ", ",", "[", "]", "{", "}", "&a ", "*a", "*b", "<<: ", "<<: *a", "!!str ",
    "!!null ", "!!set ", "!!binary ", "!!int ", "!!float ", "!!bool ", "!!timestamp ", "!!map ",
    "!!seq ", "!!omap ", "!!merge ", "!!python/name:os.system ", "!local ", "%YAML 1.1\n",
    "%TAG ! tag:x,2000:\n", "---\n", "...\n", "|\n", ">-\n", "'", '"', "\\", "#", "\t", "\n",
    "\r\n", "  ", "\ufeff", "\u2028", "\x85", "~", "null", "{x}", "{grip}", "@", "`", "%",
]
CHARACTERS = st.one_of(st.sampled_from(YAML_TOKENS), st.text(max_size=6))
TEXT_OPERATIONS = ("delete", "insert", "replace", "truncate", "duplicate_line", "delete_line",
                   "swap_lines", "indent", "dedent")


def mutate_text(text: str, data: st.DataObject) -> str:
    operation = data.draw(st.sampled_from(TEXT_OPERATIONS), label="operation")
    if operation in ("delete", "insert", "replace", "truncate"):
        start = data.draw(st.integers(0, len(text)), label="start")
        if operation == "truncate":
            return text[:start]
        end = min(len(text), start + data.draw(st.integers(0, 8), label="length"))
        inserted = "" if operation == "delete" else data.draw(CHARACTERS, label="text")
        return text[:start] + inserted + (text[end:] if operation != "insert" else text[start:])
    lines = text.split("\n")
    index = data.draw(st.integers(0, len(lines) - 1), label="line")
    if operation == "duplicate_line":
        lines.insert(index, lines[index])
    elif operation == "delete_line":
        del lines[index]
    elif operation == "swap_lines":
        other = data.draw(st.integers(0, len(lines) - 1), label="other line")
        lines[index], lines[other] = lines[other], lines[index]
    elif operation == "indent":
        lines[index] = data.draw(st.sampled_from([" ", "  ", "\t", "    "])) + lines[index]
    else:
        lines[index] = lines[index][data.draw(st.integers(1, 4)):]
    return "\n".join(lines)


def mutated_text(data: st.DataObject) -> str:
    text = data.draw(st.sampled_from(TEXT_SEEDS), label="seed")
    for _ in range(data.draw(st.integers(1, 5), label="edits")):
        text = mutate_text(text, data)
    return text


# -- (a) data-level mutations ----------------------------------------------------------------------


@FAST
@given(data=st.data())
def test_mutated_tree_data_loads_or_raises_tree_error(data, sandbox):
    check(mutated_data_text(data), sandbox)


@FAST
@given(seed=st.sampled_from(DATA_SEEDS), node_type=NAMES)
def test_any_node_type_name_loads_or_raises_tree_error(seed, node_type, sandbox):
    doc = copy.deepcopy(seed)
    root = doc["root"]
    doc["root"] = {node_type: next(iter(root.values()))} if isinstance(root, dict) else node_type
    check(yaml.safe_dump(doc, sort_keys=False), sandbox)


@FAST
@given(seed=st.sampled_from(DATA_SEEDS), key=st.sampled_from([*TOP_LEVEL_KEYS, "extra"]),
       value=JSON_VALUES)
def test_any_top_level_value_loads_or_raises_tree_error(seed, key, value, sandbox):
    doc = {**copy.deepcopy(seed), key: value}
    check(yaml.safe_dump(doc, sort_keys=False), sandbox)


# -- (b) text-level mutations ----------------------------------------------------------------------


@FAST
@given(data=st.data())
def test_mutated_tree_text_loads_or_raises_tree_error(data, sandbox):
    check(mutated_text(data), sandbox)


@settings(FAST, max_examples=50)
@given(seed=st.sampled_from(TEXT_SEEDS), data=st.data())
def test_mutated_file_bytes_load_or_raise_tree_error(seed, data, sandbox):
    raw = bytearray(seed.encode("utf-8"))
    for _ in range(data.draw(st.integers(1, 4), label="flips")):
        index = data.draw(st.integers(0, len(raw) - 1), label="index")
        raw[index] = data.draw(st.integers(0, 255), label="byte")
    path = sandbox / "bytes.yaml"
    path.write_bytes(bytes(raw))
    try:
        load_tree(path, REGISTRY)
    except TreeError as error:
        check_error(error)


# -- (c) pathological inputs -----------------------------------------------------------------------


class TooSlow(BaseException):
    """Not an Exception: the loader's ``except Exception`` around node checks must not eat it."""


@contextlib.contextmanager
def time_limit(seconds: float):
    """Fail (raise TooSlow) when the body runs longer than ``seconds`` (main thread, Unix)."""

    def expire(signum, frame):
        raise TooSlow(f"took longer than {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _laughs(levels: int, width: int = 10) -> str:
    lines = ["version: 1", "root: success", "blackboard:",
             f"  a0: &a0 [{', '.join(['lol'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"  a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


def _merge_laughs(levels: int) -> str:
    lines = ["version: 1", "root: success", "blackboard:", "  m0: &m0 {k0: 1, k1: 2}"]
    for i in range(1, levels):
        lines.append(f"  m{i}: &m{i} {{<<: [*m{i - 1}, *m{i - 1}], v{i}: [*m{i - 1}, *m{i - 1}]}}")
    return "\n".join(lines) + "\n"


_FIVE_MB = 5 * 1024 * 1024
#: name -> (text, a substring of the expected diagnostic, or None when any outcome will do)
PATHOLOGICAL: dict[str, tuple[str, str | None]] = {
    "empty": ("", "a tree file is a mapping"),
    "whitespace": (" \n\t\n  \n", None),
    "only_comments": ("# nothing\n# but comments\n", "a tree file is a mapping"),
    "null": ("null\n", "got null"),
    "tilde": ("~\n", "got null"),
    "document_markers": ("---\n...\n", None),
    "bom_only": ("\ufeff", None),
    "scalar": ("just text\n", "got str"),
    "list": ("- version: 1\n- root: success\n", "got list"),
    "version_only": ("version: 1\n", "missing 'root'"),
    "lists_5000_deep": ("version: 1\nroot: " + "[" * 5000 + "]" * 5000 + "\n",
                        "YAML nesting is too deep"),
    "maps_5000_deep": ("version: 1\nroot: " + "{a: " * 5000 + "success" + "}" * 5000 + "\n",
                       "YAML nesting is too deep"),
    "block_lists_3000_deep": ("version: 1\nroot:\n" + "".join(" " * i + "- \n"
                                                              for i in range(3000)), None),
    "lists_300_deep": ("version: 1\nroot: success\nblackboard: {x: " + "[" * 300 + "]" * 300
                       + "}\n", "nesting deeper than 200 levels"),
    "decorators_70_deep": ("version: 1\nroot: " + "{inverter: {child: " * 70 + "success"
                           + "}}" * 70 + "\n", None),
    "billion_laughs": (_laughs(9), "document expands to more than 200000 values"),
    "billion_laughs_wide": (_laughs(4, width=1000), "document expands to more than"),
    "merge_key_laughs": (_merge_laughs(40), None),
    "recursive_alias": ("version: 1\nroot: success\nblackboard: {x: &a [*a, *a]}\n",
                        "nesting deeper than 200 levels"),
    "recursive_merge": ("version: 1\nroot: success\nblackboard: {x: &a {<<: *a}}\n", None),
    "alias_to_own_node": ("version: 1\nsubtrees: {s: &s {inverter: {child: *s}}}\nroot: *s\n",
                          None),
    "comment_5mb": ("version: 1\nroot: success\n#" + "x" * _FIVE_MB + "\n", None),
    "string_5mb": ("version: 1\nroot: {log: {message: '" + "y" * _FIVE_MB + "'}}\n", None),
    "wide_blackboard_5mb": ("version: 1\nroot: success\nblackboard:\n" + "".join(
        f"  k{i}: {'z' * 5000}\n" for i in range(1024)), None),
    "comment_near_max_bytes": ("version: 1\nroot: success\n#" + "x" * (MAX_BYTES - 100) + "\n",
                               None),
    "string_near_max_bytes": ("version: 1\nroot: {log: {message: '" + "y" * (MAX_BYTES - 100)
                              + "'}}\n", None),
    "over_max_bytes": ("version: 1\nroot: success\n#" + "x" * MAX_BYTES + "\n",
                       f"file is larger than {MAX_BYTES} bytes"),
}


@pytest.mark.parametrize("name", sorted(PATHOLOGICAL))
def test_pathological_input_is_handled_quickly(name, sandbox):
    text, expected = PATHOLOGICAL[name]
    with time_limit(15):  # a hang guard, not a performance assertion
        spec = check(text, sandbox)
    if expected is not None:
        assert spec is None, f"{name} loaded"
        with pytest.raises(TreeError, match=re.escape(expected)):
            load_tree_text(text, REGISTRY, file="fuzz.yaml", directory=sandbox)


# -- the long run ----------------------------------------------------------------------------------


@pytest.mark.slow
@settings(FAST, max_examples=10_000)
@given(data=st.data())
def test_ten_thousand_mutated_inputs(data, sandbox):
    if data.draw(st.booleans(), label="text level"):
        check(mutated_text(data), sandbox)
    else:
        check(mutated_data_text(data), sandbox)


# -- regressions: inputs that escaped the loader as other exceptions -------------------------------


def _chain(links: int, link: str) -> str:
    body = "".join(f"  s{i}: " + link.format(next=f"s{i + 1}") + "\n" for i in range(links))
    return f"version: 1\nsubtrees:\n{body}  s{links}: success\nroot: {{subtree: s0}}\n"


FORMER_CRASHES = {
    # PyYAML's constructors of explicitly tagged scalars raised IndexError, KeyError and
    # AttributeError, which yaml_source did not catch
    "int-tag-empty": "version: 1\nroot: {wait: {ticks: !!int ''}}\n",
    "int-tag-sign-only": "version: 1\nroot: {wait: {ticks: !!int '-'}}\n",
    "float-tag-empty": "version: 1\nroot: {wait: {seconds: !!float ''}}\n",
    "bool-tag-bad-value": "version: 1\nroot: {wait: {ticks: !!bool maybe}}\n",
    "timestamp-tag-bad-value": "version: 1\nroot: {wait: {ticks: !!timestamp hello}}\n",
    # OverflowError: float() of an int beyond float range
    "huge-int-tick-period": "version: 1\nroot: success\ntick_period_s: 1" + "0" * 400 + "\n",
    "huge-int-parameter": "version: 1\nroot: {wait: {seconds: 1" + "0" * 400 + "}}\n",
    # ValueError from Path.resolve() on an embedded NUL
    "nul-in-include-path": 'version: 1\nroot: {include: "a\\0b"}\n',
    # RecursionError: the loader recursed once per subtree reference
    "subtree-chain-600": _chain(600, "{{subtree: {next}}}"),
    "decorated-subtree-chain-200": _chain(200, "{{inverter: {{child: {{subtree: {next}}}}}}}"),
}


@pytest.mark.parametrize("name", sorted(FORMER_CRASHES))
def test_former_crash_loads_or_raises_tree_error(name, sandbox):
    check(FORMER_CRASHES[name], sandbox)


@pytest.mark.parametrize("tagged", [
    '!!python/object/apply:os.system ["echo pwned"]',
    "!!python/object:os.system {a: 1}",
    "!!set {a, b}",
    "!!omap [a: 1]",
    "!!str [not, a, string]",
])
def test_tags_on_collections_are_reported(tagged, sandbox):
    # these were silently dropped: only scalar tags were checked
    text = f"version: 1\nroot: {{set_blackboard: {{key: payload, value: {tagged}}}}}\n"
    with pytest.raises(TreeError, match="unsupported YAML tag"):
        load_tree_text(text, REGISTRY, file="fuzz.yaml", directory=sandbox)


def test_diagnostics_print_as_one_line_each(sandbox):
    # names from the file are quoted as they are; a newline in one used to split the CLI's line
    text = 'version: 1\n"a\\nb": 1\nroot: {"x\\r\\ny": {}}\n'
    with pytest.raises(TreeError) as raised:
        load_tree_text(text, REGISTRY, file="fuzz.yaml", directory=sandbox)
    assert len(raised.value.diagnostics) == 2
    for diagnostic in raised.value.diagnostics:
        assert "\n" not in str(diagnostic) and "\r" not in str(diagnostic), diagnostic
    assert len(str(raised.value).splitlines()) == 2


# -- regressions: merge overrides, expansion and size limits ---------------------------------------


def test_merge_keys_may_be_overridden(sandbox):
    text = textwrap.dedent("""\
        version: 1
        subtrees:
          base: {sequence: &base {memory: true, children: [success]}}
        root:
          sequence:
            <<: *base
            memory: false
        """)
    spec = load_tree_text(text, REGISTRY, file="fuzz.yaml", directory=sandbox)
    assert spec.root.params["memory"] is False


def test_subtree_bomb_is_rejected_quickly(sandbox):
    text = _chain(40, "{{sequence: {{memory: true, children: [{{subtree: {next}}}, "
                  "{{subtree: {next}}}]}}}}")
    with time_limit(3):
        assert check(text, sandbox) is None


@pytest.mark.slow
def test_five_megabytes_of_values_are_rejected_quickly(sandbox):
    text = "version: 1\nroot: success\nblackboard: {l: [" + "1," * (_FIVE_MB // 2) + "]}\n"
    with time_limit(10):
        assert check(text, sandbox) is None


@pytest.mark.slow
def test_densest_file_within_the_size_limit_loads_in_bounded_time(sandbox):
    # the value limit is checked after PyYAML has composed the whole file, so the worst case is
    # a file of MAX_BYTES dense values: about 12 s on a 2-core CI machine
    head = "version: 1\nroot: success\nblackboard: {l: ["
    text = head + "a," * ((MAX_BYTES - len(head) - 4) // 2) + "]}\n"
    assert len(text.encode()) <= MAX_BYTES
    with time_limit(60):
        assert check(text, sandbox) is None


# -- regressions: aliases of merged mappings -------------------------------------------------------


def test_aliased_mapping_with_merge_override_can_be_reused(sandbox):
    text = textwrap.dedent("""\
        version: 1
        subtrees:
          base: {sequence: &base {memory: true, children: [success]}}
          fast: {sequence: &fast {<<: *base, memory: false}}
        root:
          selector:
            memory: true
            children:
              - {sequence: *fast}
        """)
    spec = load_tree_text(text, REGISTRY, file="fuzz.yaml", directory=sandbox)
    assert spec.root.children["children"][0].params["memory"] is False
