"""The README says what the code does: the generated reference, the quickstart, the examples."""

from __future__ import annotations

import re

from bt_assembly.tree.reference import BEGIN, END, markdown

from conftest import REPO, cli

README = (REPO / "README.md").read_text(encoding="utf-8")


def test_node_reference_matches_the_catalogue(registry):
    section = README.split(BEGIN, 1)[1].split(END, 1)[0]
    assert section.strip() == markdown(registry.catalogue).strip(), "run `make docs`"


def test_quickstart_is_two_commands_and_ci_runs_the_test_one():
    block = re.search(r"## Quickstart\n\n```sh\n(.*?)```", README, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in block.strip().splitlines()]
    assert commands == ["make demo", "make test"]
    ci = (REPO / ".ci" / "run").read_text()
    assert re.search(r"^make test$", ci, re.M)


def test_readme_substitution_example_runs():
    command = re.search(r"^bt-assembly (run demo --substitute '([^']+)')$", README, re.M)
    assert command, "the README's substitution example is missing"
    result = cli("run", "demo", "--quiet", "--substitute", command.group(2))
    assert result.returncode == 0, result.stderr
    assert "slip declared" not in result.stdout  # the recovery branch never ran


def test_readme_substitutions_file_runs(tmp_path):
    block = re.search(r"```yaml\n(substitutions:\n.*?)```", README, re.S).group(1)
    rules = tmp_path / "rules.yaml"
    rules.write_text(block)
    result = cli("run", "demo", "--quiet", "--substitutions", str(rules))
    assert result.returncode == 0, result.stderr
    assert "pushing the heavy object with a firm grip" in result.stdout
    assert "slip declared" not in result.stdout  # the firm grip held the first push


def test_slip_transfer_tables_are_the_committed_reports():
    """Every row of the README's leave-one-domain-out and shipped-trees tables is a row of
    reports/slip/transfer.md, and every row of the task's campaign tables (the shipped tree, the
    paper's guard and the two baselines; the shipped tree and the baselines in the wide world)
    agrees with its summary in reports/campaigns/."""
    import json

    report = (REPO / "reports" / "slip" / "transfer.md").read_text(encoding="utf-8")
    section = README.split("### Slip detection across domains", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines()
            if line.startswith("| `") and " / " in line and ("paper_" in line or "grasp_"
                                                              in line or "| `assembly" in line
                                                              or "task_guard" in line)]
    assert len(rows) >= 16, "the README lost its transfer tables"
    assert [row for row in rows if row not in report] == []
    for tree in ("assembly", "assembly_paper", "assembly_no_guard", "assembly_firm",
                 "assembly_1000", "assembly_wide", "assembly_no_guard_wide",
                 "assembly_firm_wide", "assembly_wide_1000"):
        summary = json.loads((REPO / "reports" / "campaigns" / tree / "summary.json").read_text())
        assert summary["campaign"].get("randomization") == (
            "wide" if "_wide" in tree else None), tree
        row = next(line for line in README.splitlines() if line.startswith(f"| `{tree}` ("))
        assert f"{summary['successes']} / {summary['episodes']}" in row
        assert f"| {summary['mean_grip_n']:.2f} / {summary['peak_grip_n']:.2f} N |" in row
        if "no guard" not in row:
            assert f"| {summary['slips_detected']} / {summary['true_slips']} |" in row
            assert f"| {summary['false_declarations']} (" in row


def test_the_assembly_sketch_is_the_shipped_tree(registry):
    """The README's assembly tree (no subtrees, no comments) loads, and is
    trees/assembly.yaml node for node: the same types and parameters in the same places."""
    from bt_assembly import load_tree, load_tree_text

    block = re.search(r"## The assembly task\n\n.*?```yaml\n(.*?)```", README, re.S).group(1)
    sketch = load_tree_text(block, registry, file="README.md")
    shipped = load_tree(REPO / "trees" / "assembly.yaml", registry)

    def shape(node):
        return (node.type, node.params,
                {k: [shape(c) for c in v] for k, v in node.children.items()})

    def choices(spec):
        chosen = [c for role in sorted(spec.plugins) for c in spec.plugins[role]]
        return [(c.role, c.name, c.params) for c in [*chosen, spec.scene]]

    assert shape(sketch.root) == shape(shipped.root)
    assert choices(sketch) == choices(shipped)


def test_the_dm_env_example_runs(capsys):
    section = README.split("**The task through `dm_env`**", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md (dm_env example)", "exec"), {})
    assert capsys.readouterr().out.startswith("1.0 {'latched': True, 'pushed': True")
