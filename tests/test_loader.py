"""Loading valid trees: expansion of subtrees and includes, defaults, references, names."""

from __future__ import annotations

import json
import textwrap

import pytest

from bt_assembly import load_tree, load_tree_text
from bt_assembly.errors import TreeError
from bt_assembly.vocabulary.params import BlackboardRef


def load(registry, text, **kwargs):
    return load_tree_text(textwrap.dedent(text), registry, file="t.yaml", **kwargs)


def test_defaults_are_filled_and_references_parsed(registry):
    spec = load(registry, """\
        version: 1
        blackboard: {n: 2, msg: hi}
        root:
          sequence:
            memory: true
            children:
              - retry: {child: {set_blackboard: {key: copy, value: "{n}"}}}
              - log: {message: "{msg} {copy}"}
        """)
    retry, log = spec.root.children["children"]
    assert retry.params == {"num_failures": 3}
    assert retry.children["child"][0].params == {"key": "copy", "value": BlackboardRef("n")}
    assert log.params == {"message": "{msg} {copy}", "level": "info"}
    assert spec.tick_period_s == 0.05 and spec.scene is None and spec.name == "t"
    json.dumps(spec.to_dict())  # the run log stores it


def test_subtrees_expand_in_place_and_take_their_name(registry):
    spec = load(registry, """\
        version: 1
        subtrees:
          recover: {sequence: {memory: true, children: [success]}}
          named: {sequence: {name: explicit, memory: true, children: [success]}}
        root:
          sequence:
            memory: true
            children:
              - subtree: recover
              - subtree: {ref: recover, name: again}
              - subtree: named
        """)
    names = [n.name for n in spec.root.children["children"]]
    assert names == ["recover", "again", "explicit"]
    assert [n.path for n in spec.nodes()][:3] == ["sequence", "sequence/recover",
                                                 "sequence/recover/success"]


def test_include_a_root_and_a_subtree_with_blackboard_defaults(registry, tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "common.yaml").write_text(textwrap.dedent("""\
        version: 1
        blackboard: {speed: 0.1, grip: gentle}
        subtrees:
          firm: {set_blackboard: {key: grip, value: firm}}
        root: {log: {message: "speed {speed}"}}
        """))
    main = tmp_path / "main.yaml"
    main.write_text(textwrap.dedent("""\
        version: 1
        blackboard: {grip: none}
        root:
          sequence:
            memory: true
            children:
              - include: lib/common.yaml
              - include: {file: lib/common.yaml, subtree: firm, name: regrip}
        """))
    spec = load_tree(main, registry)
    first, second = spec.root.children["children"]
    assert first.type == "log" and second.name == "regrip"
    assert spec.blackboard == {"grip": "none", "speed": 0.1}  # the including file wins
    assert first.location.file.endswith("common.yaml") and first.location.line == 5
    assert len(spec.files) == 2


def test_reference_type_is_checked_against_the_initial_value(registry):
    with pytest.raises(TreeError) as error:
        load(registry, """\
            version: 1
            blackboard: {seconds: soon}
            root: {wait: {seconds: "{seconds}"}}
            """)
    assert "blackboard key 'seconds' expects float, got str 'soon'" in str(error.value)


def test_a_key_written_by_a_node_may_be_referenced(registry):
    spec = load(registry, """\
        version: 1
        root:
          sequence:
            memory: true
            children:
              - set_blackboard: {key: later, value: 1}
              - check_blackboard: {key: later, op: "==", value: 1}
        """)
    assert spec.root.children["children"][1].params["key"] == "later"


def test_every_problem_is_reported_sorted_by_position(registry):
    with pytest.raises(TreeError) as error:
        load(registry, """\
            version: 2
            colour: red
            root: {sequence: {memory: true, children: [nope, {wait: {}}]}}
            """)
    lines = str(error.value).splitlines()
    assert lines == [
        "t.yaml:1:10: unsupported version 2; this loader reads version 1",
        "t.yaml:2:1: unknown top-level key 'colour'",
        "t.yaml:3:44: unknown node type 'nope'",
        "t.yaml:3:50: 'wait': give exactly one of 'ticks' and 'seconds'",
    ]


def test_yaml_anchors_and_merge_keys_work(registry):
    spec = load(registry, """\
        version: 1
        subtrees:
          base: &base {memory: true, children: [success]}
        root:
          sequence:
            <<: *base
            name: merged
        """)
    assert spec.root.name == "merged" and spec.root.params == {"memory": True}


def test_an_unknown_subtree_is_the_one_problem_not_the_keys_it_would_write(registry):
    # the subtree that would have written 'later' is missing: its reader is not blamed too
    with pytest.raises(TreeError) as error:
        load(registry, """\
            version: 1
            subtrees:
              writes_later: {set_blackboard: {key: later, value: 1}}
            root:
              sequence:
                memory: true
                children:
                  - subtree: writes_latr
                  - check_blackboard: {key: later, op: exists}
            """)
    assert str(error.value).splitlines() == [
        "t.yaml:8:18: unknown subtree 'writes_latr' (did you mean 'writes_later'?); available: "
        "writes_later"]


def test_an_unreadable_node_is_named_where_a_key_has_no_writer(registry):
    with pytest.raises(TreeError) as error:
        load(registry, """\
            version: 1
            root:
              sequence:
                memory: true
                children:
                  - set_blackbord: {key: later, value: 1}
                  - check_blackboard: {key: later, op: exists}
            """)
    assert "t.yaml:7:33: unknown blackboard key 'later': no initial value in 'blackboard' and " \
        "no node read here writes it (the node at 6:9 could not be read: the writer may be " \
        "there)" in str(error.value)


def test_an_unused_subtree_is_read_but_its_keys_stay_out_of_the_tree(registry):
    spec = load(registry, """\
        version: 1
        subtrees:
          later: {check_blackboard: {key: nowhere, op: exists}}
          base: &base {memory: true, children: [success]}
        root:
          sequence: {<<: *base}
        """)
    assert spec.root.type == "sequence" and "nowhere" not in spec.written


def test_subtree_ports_bind_values_and_remap_keys(registry):
    spec = load(registry, """\
        version: 1
        blackboard: {chosen: green}
        subtrees:
          announce:
            sequence:
              memory: true
              children:
                - set_blackboard: {key: last, value: "{color}"}
                - log: {message: "now {color} ({count:.1f})"}
        root:
          sequence:
            memory: true
            children:
              - subtree: {ref: announce, ports: {color: red, count: 2}}
              - subtree: {ref: announce, name: again, ports: {color: "{chosen}", count: 3}}
        """)
    first, second = spec.root.children["children"]
    (set_first, log_first) = first.children["children"]
    assert set_first.params["value"] == "red" and log_first.params["message"] == "now red (2.0)"
    (set_second, log_second) = second.children["children"]
    assert set_second.params["value"] == BlackboardRef("chosen")  # a remap reads 'chosen'
    assert log_second.params["message"] == "now {chosen} (3.0)"
    assert (first.name, second.name) == ("announce", "again")


def test_a_port_the_subtree_does_not_have_is_an_error(registry):
    with pytest.raises(TreeError) as error:
        load(registry, """\
            version: 1
            subtrees:
              announce: {log: {message: "now {color}"}}
            root:
              subtree: {ref: announce, ports: {colour: red}}
            """)
    assert str(error.value).splitlines() == [
        "t.yaml:3:29: unknown blackboard key 'color': no initial value in 'blackboard' and no "
        "node writes it",
        "t.yaml:5:36: subtree 'announce' has no port 'colour' (no '{colour}' in it) (did you "
        "mean 'color'?)"]
    with pytest.raises(TreeError, match="'ports' maps the subtree's port names"):
        load(registry, """\
            version: 1
            subtrees:
              announce: {log: {message: "now {color}"}}
            root:
              subtree: {ref: announce, ports: [red]}
            """)
