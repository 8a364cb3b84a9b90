"""Hostile vision weights: a weights file is data, never code (issue 16, item 1).

Each case below is a weights file (``NAME.pt`` and its metadata ``NAME.json``) someone could
hand over: a model yaml that would make ultralytics evaluate code or unpickle a file, unknown
keys, numbers out of range, non-finite tensors, non-regular files. Every one must end in a
one-line :class:`UsageError` that names the file, with no code run and no hang.
"""

from __future__ import annotations

import json
import os
import shutil
import textwrap
import zipfile

import pytest
import yaml

from bt_assembly.errors import UsageError
from bt_assembly.vision import weights_file
from bt_assembly.vision.weights_file import (
    DEFAULT_WEIGHTS,
    build_network,
    load_weights,
    metadata_path,
)
from bt_assembly.vision.yolo import YoloObbDetector

from conftest import cli, deadline

SHIPPED_META = json.loads(metadata_path(DEFAULT_WEIGHTS).read_text())


@pytest.fixture(autouse=True)
def bounded_time():
    """A regression that blocks (a FIFO opened for reading) fails after 30 s instead of hanging
    the suite: SIGALRM interrupts the blocking system call."""
    with deadline(30):
        yield


def weights(tmp_path, meta=None, state=None, name="w"):
    """A copy of the shipped weights in ``tmp_path``, with its metadata and tensors replaced
    when given; returns the ``.pt`` path."""
    import torch

    target = tmp_path / f"{name}.pt"
    if state is None:
        shutil.copyfile(DEFAULT_WEIGHTS, target)
    else:
        torch.save(state, target)
    metadata_path(target).write_text(json.dumps(SHIPPED_META if meta is None else meta))
    return target


def with_model_yaml(edit):
    """The shipped metadata with its model yaml parsed, edited by ``edit(cfg)``, dumped back."""
    cfg = yaml.safe_load(SHIPPED_META["model_yaml"])
    edit(cfg)
    return {**SHIPPED_META, "model_yaml": yaml.safe_dump(cfg)}


def shipped_state():
    import torch

    return torch.load(DEFAULT_WEIGHTS, weights_only=True)


def refused(path, match):
    """The error loading the detector from ``path``: one line, naming the file, matching."""
    with pytest.raises(UsageError, match=match) as caught:
        YoloObbDetector(weights=str(path))
    message = str(caught.value)
    assert "\n" not in message and str(path) in message
    return message


def touch_command(marker):
    return f"__import__('os').system('touch {marker}') or __import__('torch').nn.SiLU()"


def test_the_shipped_weights_pass_every_check():
    state, meta = load_weights(DEFAULT_WEIGHTS)
    assert meta["names"] == ["black", "blue", "red", "green"] and meta["imgsz"] == 320
    assert weights_file.check_model_yaml(meta["model_yaml"], 4) == {
        "nc": 4, "depth_multiple": 0.33, "width_multiple": 0.125, "max_channels": 1024}
    assert build_network(meta["model_yaml"], meta["names"], state) is not None


def test_an_activation_string_runs_no_code(tmp_path):
    marker = tmp_path / "pwned"
    meta = with_model_yaml(lambda cfg: cfg.update(activation=touch_command(marker)))
    path = weights(tmp_path, meta)
    refused(path, r"differs at 'activation' \(an unknown key\)")
    with pytest.raises(UsageError, match="unknown key"):
        build_network(meta["model_yaml"], meta["names"])  # the public builder checks it too
    assert not marker.exists()


def test_a_module_name_that_unpickles_a_file_runs_no_code(tmp_path):
    # ultralytics looks a module name up in its globals and calls it with the layer's args:
    # 'torch_safe_load' unpickles the file its argument names, and unpickling runs code
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    evil.write_bytes(b"cos\nsystem\n(S'touch " + str(marker).encode() + b"'\ntR.")
    meta = with_model_yaml(
        lambda cfg: cfg["backbone"].__setitem__(0, [-1, 1, "torch_safe_load", [repr(str(evil))]]))
    refused(weights(tmp_path, meta), r"differs at backbone\[0\]\[2\]")
    assert not marker.exists()


@pytest.mark.parametrize("edit, where", [
    (lambda c: c["head"][0].__setitem__(2, "nn.Identity"), r"head\[0\]\[2\]"),
    (lambda c: c["head"][-1][3].__setitem__(0, "__import__('os')"), r"head\[12\]\[3\]\[0\]"),
    (lambda c: c["head"][-1][3].__setitem__(0, 4), r"head\[12\]\[3\]\[0\]"),  # 'nc', a name
    (lambda c: c["backbone"][2].__setitem__(1, 300), r"backbone\[2\]\[1\]"),
    (lambda c: c["backbone"][2][3].__setitem__(1, 1), r"backbone\[2\]\[3\]\[1\]"),  # True != 1
    (lambda c: c["head"].append([-1, 1, "Conv", [64, 3, 2]]), r"head \(not a list of 13\)"),
    (lambda c: c.update(scales={"n": [0.33, 0.25, 1024]}), "'scales'"),
    (lambda c: c.update(end2end=True), "'end2end'"),
    (lambda c: c.update(reg_max=64), "'reg_max'"),
    (lambda c: c.update(kpt_shape=[17, 3]), "'kpt_shape'"),
    (lambda c: c.pop("backbone"), r"backbone \(missing\)"),
])
def test_a_model_yaml_other_than_the_projects_is_refused(tmp_path, edit, where):
    refused(weights(tmp_path, with_model_yaml(edit)), f"not bt-assembly's .*differs at {where}")


@pytest.mark.parametrize("edit, match", [
    (lambda c: c.update(width_multiple=1.0), "'width_multiple' must be a number in"),
    (lambda c: c.update(depth_multiple=float("nan")), "'depth_multiple' must be a number in"),
    (lambda c: c.update(depth_multiple="0.33"), "'depth_multiple' must be a number in"),
    (lambda c: c.update(max_channels=10**9), "'max_channels' must be an integer in"),
    (lambda c: c.update(nc=5), r"'nc' must be the number of names \(4\)"),
])
def test_the_tunable_numbers_are_bounded(tmp_path, edit, match):
    refused(weights(tmp_path, with_model_yaml(edit)), match)


def test_a_smaller_network_within_the_bounds_is_built_from_the_projects_definition():
    meta = with_model_yaml(lambda c: c.update(width_multiple=0.0625))
    network = build_network(meta["model_yaml"], meta["names"])
    assert network.yaml["width_multiple"] == 0.0625 and "activation" not in network.yaml
    shipped = build_network(SHIPPED_META["model_yaml"], SHIPPED_META["names"])
    assert sum(p.numel() for p in network.parameters()) < \
        sum(p.numel() for p in shipped.parameters())


@pytest.mark.parametrize("model_yaml, match", [
    ("[unclosed", "not valid YAML"),
    ("[" * 2000 + "]" * 2000, "not valid YAML"),  # nesting deeper than the parser's recursion
    ("- 1\n- 2\n", "not a mapping"),
    # an alias bomb (2 ** 40 items if expanded) beside the project's definition: only walked
    # as far as the project's definition goes
    (SHIPPED_META["model_yaml"] + "bomb0: &a0 [1, 1]\n" + "".join(
        f"bomb{i}: &a{i} [*a{i - 1}, *a{i - 1}]\n" for i in range(1, 40)),
     "differs at 'bomb0' \\(an unknown key\\)"),
    (17, "must be a string"),
    ("#" * (weights_file.MAX_MODEL_YAML_CHARS + 1), "longer than"),
])
def test_a_malformed_model_yaml_is_one_line(tmp_path, model_yaml, match):
    refused(weights(tmp_path, {**SHIPPED_META, "model_yaml": model_yaml}), match)


@pytest.mark.parametrize("change, match", [
    ({"loader": "os.system"}, "unknown key 'loader'"),
    ({"names": []}, "'names' must be a list of 1 to 16"),
    ({"names": [f"c{i}" for i in range(17)]}, "'names' must be a list of 1 to 16"),
    ({"names": "black"}, "'names' must be a list"),
    ({"names": ["black", "blue", "red", 4]}, "class name 4 is not"),
    ({"names": ["black", "blue", "red", "x" * 33]}, "is not 1 to 32 printable"),
    ({"names": ["black", "blue", "red", "gr\neen"]}, "is not 1 to 32 printable"),
    ({"names": ["black", "blue", "red", "red"]}, "not distinct"),
    ({"imgsz": 100}, "'imgsz' must be a multiple of 32"),
    ({"imgsz": 32 * 10**6}, "'imgsz' must be a multiple of 32"),
    ({"imgsz": 320.0}, "'imgsz' must be a multiple of 32"),
    ({"imgsz": True}, "'imgsz' must be a multiple of 32"),
    ({"training": [1, 2]}, "'training' must be a mapping"),
    ({"format": "bt-assembly-block-obb/2"}, "metadata is not"),
])
def test_the_metadata_is_checked(tmp_path, change, match):
    refused(weights(tmp_path, {**SHIPPED_META, **change}), match)


def test_a_missing_metadata_key_is_refused(tmp_path):
    meta = {k: v for k, v in SHIPPED_META.items() if k != "imgsz"}
    refused(weights(tmp_path, meta), "metadata lacks 'imgsz'")


@pytest.mark.parametrize("text, match", [
    ('"imgsz": 320', '"imgsz": NaN'),
    ('"imgsz": 320', '"imgsz": 320, "imgsz": 320'),
    ('"imgsz": 320', '"imgsz": 1' + "0" * 5000),
])
def test_the_metadata_is_strict_json(tmp_path, text, match):
    path = weights(tmp_path)
    raw = json.dumps(SHIPPED_META)
    assert text in raw
    metadata_path(path).write_text(raw.replace(text, match, 1))
    refused(path, "unreadable metadata")


@pytest.mark.parametrize("value, match", [
    (float("nan"), "holds NaN or infinite values"),
    (float("inf"), "holds NaN or infinite values"),
    (1e30, r"holds values beyond \+-65504"),
])
def test_non_finite_or_huge_tensors_are_refused_naming_the_tensor(tmp_path, value, match):
    state = shipped_state()
    key = "model.22.cv2.0.0.conv.weight"
    state[key] = state[key].float()
    state[key][0, 0, 0, 0] = value
    message = refused(weights(tmp_path, state=state), match)
    assert key in message


def test_tensors_of_the_wrong_kind_are_refused(tmp_path):
    import torch

    key = "model.0.conv.weight"
    for replace, match in (
            (lambda t: t.to(torch.complex64), "has dtype complex64"),
            (lambda t: t.to(torch.int64), "has dtype int64, the network's is float32"),
            (lambda t: t.to(torch.bool), "has dtype bool"),
            (lambda t: torch.zeros(1, dtype=torch.float16).expand(10**4, 10**4),
             "not a contiguous tensor within its storage"),
            (lambda t: t.to_sparse(), "not a plain dense"),
            (lambda t: torch.zeros(3), "do not fit the network")):
        state = shipped_state()
        state[key] = replace(state[key])
        message = refused(weights(tmp_path, state=state), match)
        assert key in message or "do not fit" in message
    state = shipped_state()
    state["model.0.conv.weight"] = [1.0, 2.0]
    refused(weights(tmp_path, state=state), "is a list, not a tensor")


def test_finite_weights_whose_output_overflows_are_refused_at_load(tmp_path):
    state = {k: (v.float().sign() * 60000.0 if v.is_floating_point() else v)
             for k, v in shipped_state().items()}
    refused(weights(tmp_path, state=state), "output on a blank image is not finite")


def test_a_legacy_torch_file_is_refused(tmp_path):
    import torch

    path = tmp_path / "w.pt"
    torch.save(shipped_state(), path, _use_new_zipfile_serialization=False)
    metadata_path(path).write_text(json.dumps(SHIPPED_META))
    refused(path, "not a torch zip archive")


def test_a_zip_whose_entries_inflate_past_the_limit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(weights_file, "MAX_TENSOR_WEIGHTS_BYTES", 1 << 20)
    path = tmp_path / "w.pt"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("w/data.pkl", bytes(2 << 20))  # 2 MiB of zeros, a few kB stored
    assert path.stat().st_size < 1 << 20
    metadata_path(path).write_text(json.dumps(SHIPPED_META))
    refused(path, "entries hold more than 1048576 bytes")


def test_a_flipped_byte_in_the_tensors_is_refused_by_its_checksum(tmp_path):
    # torch reads a zip record without checking its CRC: the flip would become a changed weight
    path = weights(tmp_path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x40
    path.write_bytes(bytes(data))
    refused(path, "does not match its checksum")


def _non_regular(tmp_path, kind, which):
    """A weights file whose ``.pt`` or ``.json`` (``which``) is ``/dev/zero``, a FIFO or a
    directory, the other one a regular copy of the shipped file."""
    path = weights(tmp_path)
    target = path if which == "pt" else metadata_path(path)
    target.unlink()
    if kind == "dev_zero":
        target.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(target)
    else:
        target.mkdir()
    return path


@pytest.mark.parametrize("which", ["pt", "json"])
@pytest.mark.parametrize("kind, what", [("dev_zero", "a device"), ("fifo", "a FIFO"),
                                        ("directory", "a directory")])
def test_non_regular_files_are_refused_without_reading(tmp_path, kind, what, which):
    path = _non_regular(tmp_path, kind, which)
    message = refused(path, f"not a regular file \\({what}\\)")
    if which == "json":
        assert "w.json" in message


def test_dev_zero_named_directly_is_refused():
    with pytest.raises(UsageError, match=r"'/dev/zero': not a regular file \(a device\)"):
        YoloObbDetector(weights="/dev/zero")


def test_a_hostile_weights_file_in_a_tree_ends_run_with_one_line(tmp_path):
    marker = tmp_path / "pwned"
    path = weights(tmp_path, with_model_yaml(
        lambda cfg: cfg.update(activation=touch_command(marker))))
    tree = tmp_path / "tree.yaml"
    tree.write_text(textwrap.dedent(f"""\
        version: 1
        name: hostile_vision
        plugins:
          vision: {{name: yolo_obb, params: {{weights: {json.dumps(str(path))}}}}}
        root: success
        """))
    validated = cli("validate", str(tree))
    assert "Traceback" not in validated.stderr and not marker.exists()
    assert validated.returncode == 2  # validate reads the weights, at the line choosing them
    (line,) = validated.stderr.strip().splitlines()
    assert line.startswith(f"{tree}:4:") and "activation" in line, line
    result = cli("run", str(tree))
    assert result.returncode != 0 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "activation" in lines[0], lines
    assert "tick" not in result.stdout  # failed while starting, before the first tick
    assert not marker.exists()


def test_ultralytics_restricted_construction_is_on_while_building(monkeypatch):
    tasks = pytest.importorskip("ultralytics.nn.tasks")
    if not hasattr(tasks, "_SafeLoad"):
        pytest.skip("this ultralytics has no restricted construction")
    seen = []
    original = tasks.parse_model

    def spy(*args, **kwargs):
        seen.append(tasks._SafeLoad.restricted())
        return original(*args, **kwargs)

    monkeypatch.setattr(tasks, "parse_model", spy)
    build_network(SHIPPED_META["model_yaml"], SHIPPED_META["names"])
    assert seen == [True] and not tasks._SafeLoad.restricted()
