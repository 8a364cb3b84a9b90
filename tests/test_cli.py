"""The command line: validate, nodes, schema, plugins, run, replay; exit codes; no tracebacks."""

from __future__ import annotations

import json
import os
import sys
import textwrap

import jsonschema
import pytest
import yaml

from bt_assembly.cli import main

from conftest import REPO, cli

TREES = sorted((REPO / "trees").glob("*.yaml"))


def write(tmp_path, text, name="tree.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_validate_builtin_trees():
    result = cli("validate", *map(str, TREES))
    assert result.returncode == 0, result.stderr
    assert result.stdout.count(": ok (") == len(TREES)


def test_validate_reports_every_problem_with_location_and_exit_2(tmp_path):
    path = write(tmp_path, """\
        version: 1
        root:
          sequence:
            memory: true
            children: [sucess, {retry: {num_failures: x, child: success}}]
        """)
    result = cli("validate", str(path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert lines == [
        f"{path}:5:16: unknown node type 'sucess' (did you mean 'success'?)",
        f"{path}:5:47: parameter 'num_failures' of 'retry' expects int, got str 'x'",
    ]
    assert "Traceback" not in result.stderr


def test_validate_missing_file(tmp_path):
    result = cli("validate", str(tmp_path / "nope.yaml"))
    assert result.returncode == 2
    assert "nope.yaml:1:1: cannot read tree file" in result.stderr


def test_nodes_lists_every_type_with_parameters(capsys):
    assert main(["nodes"]) == 0
    out = capsys.readouterr().out
    for name in ("sequence", "selector", "parallel", "retry", "timeout", "inverter", "repeat",
                 "one_shot", "eternal_guard", "failure_is_success", "success_is_failure",
                 "running_is_failure", "success", "failure", "running", "wait",
                 "set_blackboard", "check_blackboard", "log"):
        assert f"\n{name}  [" in f"\n{out}"
    assert "num_failures: int, default 3 -- Failures allowed" in out


def test_nodes_json(capsys):
    assert main(["nodes", "--json"]) == 0
    types = {t["name"]: t for t in json.loads(capsys.readouterr().out)}
    assert types["retry"]["kind"] == "decorator"
    assert types["set_blackboard"]["writes"] == [{"key": "<value of 'key'>",
                                                 "description": "The value written."}]
    assert types["sequence"]["params"][0]["name"] == "memory"


def test_schema_accepts_the_builtin_trees_and_rejects_bad_types(tmp_path, capsys):
    out = tmp_path / "schema.json"
    assert main(["schema", "--out", str(out)]) == 0
    schema = json.loads(out.read_text())
    jsonschema.Draft7Validator.check_schema(schema)
    validator = jsonschema.Draft7Validator(schema)
    for tree in TREES:
        errors = list(validator.iter_errors(yaml.safe_load(tree.read_text())))
        assert not errors, f"{tree}: {errors[0].message}"
    bad = {"version": 1, "root": {"retry": {"num_failures": "three", "child": "success"}}}
    assert list(validator.iter_errors(bad))
    unknown = {"version": 1, "root": {"sequense": {"memory": True, "children": ["success"]}}}
    assert list(validator.iter_errors(unknown))
    # a plugin's parameters are its own: a typo in them, or a wrong type, is caught too
    for plugins in ({"slip_detector": {"name": "heuristic", "params": {"thresh": 3}}},
                    {"slip_aggregator": {"name": "vote", "params": {"window": "ten"}}},
                    {"observers": [{"name": "jsonl", "params": {}}]}):  # path is required
        assert list(validator.iter_errors({"version": 1, "plugins": plugins, "root": "success"}))
    faulty = {"version": 1, "root": "success",
              "faults": [{"load_cell_stuck": {"when": "slip_guard_active", "after": 1.0}}]}
    assert list(validator.iter_errors(faulty))
    good = {"version": 1, "root": "success", "scene": {"name": "assembly", "params": {
        "randomize": False}}, "plugins": {"slip_detector": {"name": "heuristic", "params": {
            "factor": 2.5, "calibration": "per_grasp"}}},
        "faults": [{"load_cell_stuck": {"when": "slip_guard_active", "after_s": 1.0}},
                   {"camera_black": {"at_s": 2.0}}]}
    assert not list(validator.iter_errors(good))
    # as the loader: a fault needs a start, and jsonl a path, so neither is valid by name alone
    assert list(validator.iter_errors({**good, "faults": ["camera_black"]}))
    assert list(validator.iter_errors({**good, "plugins": {"observers": ["jsonl"]}}))


def test_plugins_lists_builtins(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "core  (bt-assembly 0.1.0)  ok" in out
    assert "observers: jsonl" in out
    assert main(["plugins", "--json"]) == 0
    names = {p["name"]: p for p in json.loads(capsys.readouterr().out)}
    assert names["core"]["status"] == "ok"
    assert "sequence" in names["core"]["provides"]["nodes"]


def test_unknown_plugin_in_option_is_a_clean_error():
    result = cli("--plugins", "builtin,nosuch", "nodes")
    assert result.returncode == 2
    assert result.stderr.startswith(
        "bt-assembly: error: --plugins names unknown plugin 'nosuch'; "
        "available: builtin, core, faults, observers")
    assert "\n" not in result.stderr.strip()


@pytest.mark.parametrize(("root", "code"), [("success", 0), ("failure", 1), ("running", 3)])
def test_run_exit_codes(tmp_path, root, code):
    path = write(tmp_path, f"version: 1\nroot: {root}\n")
    assert main(["run", str(path), "--max-ticks", "5", "--quiet"]) == code


def test_run_prints_the_tree_when_it_changes(tmp_path, capsys):
    path = write(tmp_path, "version: 1\nroot: {sequence: {memory: true, children: "
                 "[{wait: {ticks: 3}}, success]}}\n")
    assert main(["run", str(path), "--ascii"]) == 0
    out = capsys.readouterr().out
    # ticks 1 and 2 change nothing but the wait's feedback: the tree is not drawn for them
    assert out.count("--- tick") == 2
    assert "{-} sequence [*]" in out
    assert "outcome: SUCCESS after 4 ticks (0.20 s simulated)" in out
    assert main(["run", str(path), "--ascii", "--verbose"]) == 0
    assert capsys.readouterr().out.count("--- tick") == 4


def test_run_builtin_tree_by_name(capsys):
    assert main(["run", "demo", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "[log]" in out and "slip declared" in out
    assert "outcome: SUCCESS" in out


def test_run_log_and_replay_print_the_same(tmp_path):
    log = tmp_path / "run.jsonl"
    ran = cli("run", "demo", "--log", str(log), "--seed", "3")
    assert ran.returncode == 0, ran.stderr
    replayed = cli("replay", str(log))
    assert replayed.returncode == 0, replayed.stderr
    assert ran.stdout.replace(f"run log: {log}\n", "") == replayed.stdout
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert records[0]["type"] == "header" and records[0]["seed"] == 3
    assert records[0]["tree"]["name"] == "demo"
    assert records[-1]["type"] == "end" and records[-1]["outcome"] == "SUCCESS"
    grips = [r["blackboard"]["grip"] for r in records[1:-1] if "grip" in r.get("blackboard", {})]
    assert grips == ["firm"]


def test_replay_rejects_a_file_that_is_not_a_run_log(tmp_path):
    bogus = write(tmp_path, '{"type": "tick"}\n', name="x.jsonl")
    result = cli("replay", str(bogus))
    assert result.returncode == 2
    assert "not a bt-assembly-runlog/1 log" in result.stderr


def test_step_waits_for_enter_and_continues_at_end_of_input(tmp_path):
    path = write(tmp_path, "version: 1\nroot: {wait: {ticks: 3}}\n")
    result = cli("run", str(path), "--step", "--quiet", input="\n\n")
    assert result.returncode == 0
    assert result.stdout.count("[Enter] next tick") == 3  # the third prompt meets end of input


def test_run_with_substitution_from_the_command_line(tmp_path, capsys):
    path = write(tmp_path, """\
        version: 1
        root:
          selector:
            memory: true
            children:
              - {running: {name: push}}
              - {log: {name: recover, message: recovered}}
        """)
    assert main(["run", str(path), "--max-ticks", "50", "--quiet",
                 "--substitute", "*/push=running*2,failure"]) == 0
    assert "recovered" in capsys.readouterr().out
    assert main(["run", str(path), "--quiet", "--substitute", "*/psh=failure"]) == 2
    assert "matches no node" in capsys.readouterr().err


def test_substitutions_from_a_file_write_what_the_replaced_node_would(tmp_path, capsys):
    path = write(tmp_path, """\
        version: 1
        root:
          sequence:
            memory: true
            children:
              - set_blackboard: {name: find, key: picked, value: nothing}
              - check_blackboard: {key: picked, op: "==", value: red}
              - log: {message: "picked {picked}"}
        """)
    rules = tmp_path / "rules.yaml"
    rules.write_text('substitutions:\n'
                     '  - {pattern: "*/find", script: "running,success", writes: {picked: red}}\n')
    assert main(["run", str(path), "--quiet"]) == 1  # the real node writes 'nothing'
    capsys.readouterr()
    assert main(["run", str(path), "--quiet", "--substitutions", str(rules)]) == 0
    out = capsys.readouterr().out
    assert "substituted */find -> running,success, writes picked" in out
    assert "picked red" in out
    for text, message in (
            ("substitutions: [{pattern: x, script: sucess}]\n", "substitution 1: invalid status"),
            ("substitutions: [{pattern: x, script: success, write: {}}]\n",
             "substitution 1: unknown key 'write'"),
            ("substitutions: [{pattern: x, script: success, writes: {'a b': 1}}]\n",
             "invalid blackboard key 'a b' in 'writes'"),
            ("[x]\n", "a substitutions file is a mapping with 'substitutions:'")):
        rules.write_text(text)
        assert main(["run", str(path), "--quiet", "--substitutions", str(rules)]) == 2
        assert message in capsys.readouterr().err


def test_argument_errors_exit_2_without_traceback():
    result = cli("run", "demo", "--max-ticks", "-4")
    assert result.returncode == 2
    assert "non-negative" in result.stderr and "Traceback" not in result.stderr
    result = cli("run", "nosuchtree")
    assert result.returncode == 2
    assert "no built-in tree 'nosuchtree'" in result.stderr


def test_a_strict_utf8_stdout_prints_undecodable_file_names(tmp_path):
    # stdout is strict in most UTF-8 locales: the surrogate escapes that undecodable bytes in a
    # file name become are printed backslash-escaped, not a UnicodeEncodeError after the work
    name = os.fsdecode(b"\xff.json")
    result = cli("schema", "--out", name, env={"PYTHONIOENCODING": "utf-8:strict"}, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout == "wrote \\udcff.json\n"
    assert json.loads((tmp_path / name).read_text())["type"] == "object"


def test_plot_to_an_unwritable_out_is_a_clean_error(tmp_path, capsys):
    log = write(tmp_path, """\
        {"type": "header", "format": "bt-assembly-runlog/1"}
        {"type": "tick", "world": {"time_s": 0.05, "load_cell_n": 2.0, "tcp_m": [0, 0.1, 0]}}
        """, name="run.jsonl")
    assert main(["plot", str(log), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"bt-assembly: error: {tmp_path}: cannot write: " \
        "Is a directory\n"


def test_nodes_lists_every_plugin_kind_with_its_parameters():
    result = cli("nodes", "--kind", "slip_detectors")
    assert result.returncode == 0, result.stderr
    assert "heuristic  [slip_detectors, slip_detectors]" in result.stdout
    assert "    factor: float, default 3.0 -- Threshold as a multiple" in result.stdout
    scenes = json.loads(cli("nodes", "--kind", "scenes", "--json").stdout)
    assembly = next(s for s in scenes if s["name"] == "assembly")
    assert {"name": "randomize", "type": "bool", "required": False, "default": True,
            "description": "Randomize friction and mass on reset.",
            "blackboard": False} in assembly["params"]
    assert cli("nodes", "--kind", "nope").returncode == 2


def test_a_reader_that_stops_early_gets_no_traceback():
    import subprocess

    process = subprocess.Popen([sys.executable, "-m", "bt_assembly", "nodes", "--kind",
                                "slip_detectors"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, env={**os.environ,
                                                            "BT_ASSEMBLY_PLUGINS": "builtin"})
    process.stdout.read(10)
    process.stdout.close()  # as `| head -c 10` does
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=60) in (0, 141)
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr


def test_trees_lists_and_shows_the_built_in_trees():
    listed = cli("trees")
    assert listed.returncode == 0, listed.stderr
    assert "assembly_paper  " in listed.stdout and "Rehearse the assembly task" in listed.stdout
    shown = cli("trees", "show", "assembly")
    assert shown.stdout == (REPO / "trees" / "assembly.yaml").read_text(encoding="utf-8")
    missing = cli("trees", "show", "asembly")
    assert missing.returncode == 2
    assert "no built-in tree 'asembly' (did you mean 'assembly'?)" in missing.stderr


def test_draw_writes_the_tree_as_dot(tmp_path):
    import pydot

    out = tmp_path / "assembly.dot"
    result = cli("draw", "assembly", "--out", str(out))
    assert result.returncode == 0, result.stderr
    (graph,) = pydot.graph_from_dot_data(out.read_text())
    names = {n.get_name().strip('"') for n in graph.get_nodes()} - {"node"}
    assert {"assembly", "assembly/push_with_recovery/guarded_push/slip_guard",
            "assembly/push_with_recovery/corrective_action/finish_push"} <= names
    assert len(names) == 18  # bt-assembly validate: 18 nodes
    edges = {(e.get_source().strip('"'), e.get_destination().strip('"'))
             for e in graph.get_edges()}
    assert ("assembly/push_with_recovery", "assembly/push_with_recovery/guarded_push") in edges
    refused = cli("draw", "assembly", "--out", str(tmp_path / "a.jpeg"))
    assert refused.returncode == 2 and "use .dot, .svg, .png or .pdf" in refused.stderr


def test_step_shows_each_tick_and_the_blackboard():
    result = cli("run", "demo", "--step", "--quiet", "--watch", "grip,nowhere", input="\nb\nc\n")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "-- tick 0  t = 0.00 s  root: RUNNING" in out and "-- tick 1  t = 0.05 s" in out
    assert "   grip = gentle" in out and "   nowhere = (not set)" in out
    assert "   back_off_m = 0.08" in out  # b: the whole blackboard
    assert "-- tick 2 " not in out  # c: ran to the end unpaused
    assert cli("run", "demo", "--watch", "grip").returncode == 2


def test_traceback_switch_shows_where_a_user_error_came_from():
    quiet = cli("run", "nope.yaml")
    assert quiet.returncode == 2 and "Traceback" not in quiet.stderr
    loud = cli("--traceback", "run", "nope.yaml")
    assert loud.returncode == 2
    assert "--- bt-assembly: traceback (BT_ASSEMBLY_DEBUG) ---" in loud.stderr
    assert loud.stderr.strip().splitlines()[-1] == quiet.stderr.strip().splitlines()[-1]


def test_the_schema_the_trees_point_to_is_shipped_and_current():
    # every shipped tree file that names a schema names ../bt-assembly.schema.json: the
    # checkout's top-level link and the package's own file (the wheel's trees sit in
    # bt_assembly/trees/)
    for tree in (REPO / "trees").glob("*.yaml"):
        first = tree.read_text(encoding="utf-8").splitlines()[0]
        if "$schema=" in first:
            target = (tree.parent / first.split("$schema=")[1].strip()).resolve()
            assert target == (REPO / "bt_assembly" / "bt-assembly.schema.json").resolve()
    shipped = (REPO / "bt_assembly" / "bt-assembly.schema.json").read_text(encoding="utf-8")
    assert cli("schema").stdout == shipped, "run `make schema`"
