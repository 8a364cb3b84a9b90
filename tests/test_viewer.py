"""bt-assembly view: the local server (what it serves, to whom) and, in headless Chromium, the
page itself: scrubbing to a slip declaration shows the guard FAILURE, the corrective action
RUNNING, slip_declared on the blackboard and the force cursor at that time."""

from __future__ import annotations

import http.client
import json
import shutil
import types
from pathlib import Path

import pytest

from bt_assembly import hookimpl
from bt_assembly.errors import UsageError
from bt_assembly.runlog import JsonlLog
from bt_assembly.testing import recorded_cell_registry, run_tree
from bt_assembly.viewer.server import ViewerServer, is_loopback, load_run

from conftest import REPO, BelowDetector, cli

TREE = """\
version: 1
scene: {name: recorded_cell, params: {readings: [3, 3, 3, 3, 3, 3, 3, 3, 0.5, 0.5, 0.5, 0.5]}}
plugins:
  slip_detector: below
  slip_aggregator: {name: vote, params: {window: 2, threshold: 2}}
blackboard: {grasp_settled: true}
root:
  selector:
    name: push_with_recovery
    memory: true
    children:
      - parallel:
          name: guarded_push
          policy: success_on_one
          children:
            - scripted: {name: push, script: "running*40,success"}
            - slip_guard: {settle_ticks: 0, lost_fraction: 0, step_fraction: 0}
      - sequence:
          name: corrective_action
          memory: true
          children:
            - log: {message: "slip declared: recovering"}
            - scripted: {name: release, script: "running*6,success"}
"""


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("viewer") / "run.jsonl"
    plugin = types.SimpleNamespace(bt_assembly_register_slip_detectors=hookimpl(
        lambda register: register("below", BelowDetector)))
    result, _ = run_tree(TREE, recorded_cell_registry(("below", plugin)),
                         observers=[JsonlLog(str(path))])
    assert result.outcome == "SUCCESS"
    return path


def get(url: str, path: str) -> tuple[int, bytes]:
    host, port = url.split("//")[1].rstrip("/").split(":")
    connection = http.client.HTTPConnection(host, int(port), timeout=10)
    connection.request("GET", path)
    response = connection.getresponse()
    return response.status, response.read()


def test_it_serves_the_page_its_files_and_the_run_and_nothing_else(run_log):
    with ViewerServer(run_log) as server:
        assert server.url.startswith("http://127.0.0.1:")
        status, page = get(server.url, "/")
        assert status == 200 and b"/static/app.js" in page
        assert get(server.url, "/static/app.js")[0] == 200
        status, body = get(server.url, "/api/run")
        run = json.loads(body)  # strict JSON: the log's NaN probabilities are text
        assert status == 200 and run["end"]["outcome"] == "SUCCESS"
        assert "NaN" in body.decode() and len(run["ticks"]) == run["end"]["ticks"]
        for path in ("/static/../server.py", "/static/%2e%2e/server.py", "/../../etc/passwd",
                     "/static/index.html/..", "/api/run/../../x", "//etc/passwd",
                     f"/{run_log}", "/static/"):
            assert get(server.url, path)[0] == 404, path


def test_it_binds_and_answers_loopback_only(run_log):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("127.8.9.10")
    assert not is_loopback("192.168.1.5") and not is_loopback("0.0.0.0")
    assert not is_loopback("not an address")
    with pytest.raises(ValueError, match="not a loopback address"):
        ViewerServer(run_log, host="0.0.0.0")
    server = ViewerServer(run_log)
    try:
        assert not server._server.verify_request(None, ("10.0.0.7", 5555))
        assert server._server.verify_request(None, ("127.0.0.1", 5555))
    finally:
        server._server.server_close()


def test_a_file_that_is_not_a_run_log_is_a_one_line_error(tmp_path):
    bad = tmp_path / "notes.txt"
    bad.write_text("hello\n")
    with pytest.raises(UsageError, match=r"notes\.txt:1: not a JSON line"):
        load_run(bad)
    result = cli("view", str(bad))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert cli("view", str(bad), "--port", "70000").returncode == 2


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def page(run_log):
    if CHROMIUM is None:
        pytest.skip("no Chromium: install Debian's chromium package (apt-get install "
                    "chromium) for the viewer's browser tests")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is a dev "
                                   "dependency: pip install -e '.[dev]'")
    with ViewerServer(run_log) as server, sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run"])
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        errors: list[str] = []
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        page.errors = errors
        yield page
        browser.close()


def node(page, name: str):
    return page.locator(f'.node[data-path$="/{name}"]')


def test_scrubbing_to_the_declaration_shows_the_guard_failed_and_the_recovery_running(
        page, run_log):
    run = load_run(run_log)
    declared = next(i for i, r in enumerate(run["ticks"]) for e in r["events"]
                    if e["kind"] == "slip")
    page.locator(".mark[data-kinds~=slip]").click()
    assert page.locator("body").get_attribute("data-tick") == str(declared)
    assert node(page, "slip_guard").get_attribute("data-status") == "FAILURE"
    assert node(page, "corrective_action").get_attribute("data-status") == "RUNNING"
    row = page.locator('#blackboard tr[data-key="slip_declared"]')
    assert row.locator("td").nth(1).inner_text() == "true"
    assert "changed" in row.get_attribute("class")
    expected = run["ticks"][declared]["time_s"] + 0.05
    assert float(page.locator("#cursor").get_attribute("data-time")) == pytest.approx(expected)
    assert page.errors == []


def test_the_keyboard_the_filter_and_collapsing(page):
    page.locator("#tick").focus()
    start = int(page.locator("body").get_attribute("data-tick"))
    page.keyboard.press("ArrowRight")
    assert int(page.locator("body").get_attribute("data-tick")) == start + 1
    page.keyboard.press("ArrowLeft")
    assert int(page.locator("body").get_attribute("data-tick")) == start
    page.locator("#filter").fill("slip_")
    keys = page.locator("#blackboard tr").evaluate_all("rows => rows.map(r => r.dataset.key)")
    assert keys and all(k.startswith("slip_") for k in keys)
    page.locator("#filter").fill("")
    guarded = page.locator('.node[data-path$="/guarded_push"] .toggle')
    guarded.click()
    assert node(page, "slip_guard").is_hidden()
    guarded.click()
    assert node(page, "slip_guard").is_visible()
    node(page, "slip_guard").click()
    assert "slip_guard (slip_guard)" in page.locator("#details").inner_text()
    assert page.errors == []


def test_a_cut_off_log_is_shown_with_a_message(run_log, tmp_path, monkeypatch, capsys):
    from bt_assembly.cli import main

    cut = tmp_path / "cut.jsonl"
    cut.write_text("".join(run_log.read_text().splitlines(keepends=True)[:-3]))
    with ViewerServer(cut) as server:
        run = json.loads(get(server.url, "/api/run")[1])
        assert run["end"] is None and run["ticks"]
    monkeypatch.setattr(ViewerServer, "serve", lambda self: self._server.server_close())
    assert main(["view", str(cut)]) == 0
    captured = capsys.readouterr()
    assert "no end record: the run was cut off" in captured.err
    assert captured.out.startswith("bt-assembly viewer: http://127.0.0.1:")


class Slow:
    """A tick observer that makes a run last: 40 ms a tick."""

    def on_start(self, header):
        pass

    def on_tick(self, record):
        import time

        time.sleep(0.04)

    def on_end(self, summary):
        pass


def test_a_live_run_updates_the_page(page, registry):
    import threading

    from bt_assembly.runner import Runner
    from bt_assembly.tree.loader import load_tree_text
    from bt_assembly.viewer.server import LiveRun

    spec = load_tree_text("version: 1\nroot: {sequence: {memory: true, children: ["
                          "{wait: {ticks: 40}}, {log: {message: done}}]}}\n", registry)
    live = LiveRun()
    runner = Runner(spec, registry, observers=[live, Slow()])
    thread = threading.Thread(target=runner.run, args=(100,))
    with ViewerServer(live=live) as server:
        thread.start()
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        assert page.locator("body").get_attribute("data-live") == "true"
        first = int(page.locator("body").get_attribute("data-tick"))
        page.wait_for_function("document.getElementById('outcome').textContent"
                               ".startsWith('outcome:')", timeout=20_000)
        thread.join()
        last = int(page.locator("body").get_attribute("data-tick"))
        assert last == len(live.ticks) - 1 and last > first  # it followed the newest tick
        assert page.locator("#outcome").inner_text() == "outcome: SUCCESS"
        assert page.locator(".node[data-path$='/log']").get_attribute("data-status") == \
            "SUCCESS"
    assert page.errors == []


def test_run_view_serves_while_the_run_goes_on(monkeypatch, capsys):
    from bt_assembly.cli import main

    served = []
    monkeypatch.setattr(ViewerServer, "wait", lambda self: served.append(self.url) or
                        self.stop())
    assert main(["run", "demo", "--quiet", "--view"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("bt-assembly viewer: http://127.0.0.1:") and served
    assert f"the viewer stays at {served[0]} until Ctrl-C" in out


@pytest.fixture(scope="module")
def campaign_folder(run_log, tmp_path_factory) -> Path:
    """A campaign's folder as eval --logs leaves it: seed 0 with its run log, seed 1 without."""
    folder = tmp_path_factory.mktemp("campaign")
    episode = {"success": True, "outcome": "SUCCESS", "safety": "succeeded",
               "failure_reason": None, "true_slips": 1, "slips_detected": 1,
               "false_declarations": 0, "detection_latency_s": [0.1], "mean_grip_n": 5.0}
    lines = [{"type": "campaign", "format": "bt-assembly-campaign/2"},
             {**episode, "seed": 0},
             {**episode, "seed": 1, "success": False, "outcome": "FAILURE",
              "safety": "failed_safe", "failure_reason": "push: no contact"}]
    (folder / "episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    (folder / "logs").mkdir()
    shutil.copy(run_log, folder / "logs" / "seed_0.jsonl")
    return folder


def test_a_campaign_folder_is_served_with_its_episode_logs(campaign_folder):
    with ViewerServer(campaign_folder) as server:
        campaign = json.loads(get(server.url, "/api/run")[1])["campaign"]
        assert [(e["seed"], e["has_log"]) for e in campaign["episodes"]] == [(0, True),
                                                                              (1, False)]
        status, body = get(server.url, "/api/run?episode=0")
        assert status == 200 and json.loads(body)["end"]["outcome"] == "SUCCESS"
        status, body = get(server.url, "/api/run?episode=1")
        assert status == 404 and "seed_1.jsonl" in json.loads(body)["error"]
        for query in ("../episodes", "0/../../x", "-1", "1e3", "", "0x1"):
            assert get(server.url, f"/api/run?episode={query}")[0] == 404, query


def test_a_campaign_page_lists_sorts_and_opens_an_episode(page, campaign_folder):
    with ViewerServer(campaign_folder) as server:
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        assert page.locator("body").get_attribute("data-page") == "campaign"
        seeds = "rows => rows.map(r => r.dataset.seed)"
        assert page.locator("#campaign tbody tr").evaluate_all(seeds) == ["0", "1"]
        page.locator("#campaign th", has_text="seed").click()  # again: descending
        assert page.locator("#campaign tbody tr").evaluate_all(seeds) == ["1", "0"]
        assert page.locator('#campaign tr[data-seed="1"]').inner_text().endswith("no log")
        page.locator('#campaign tr[data-seed="0"] a').click()
        page.wait_for_selector("body[data-ready=true] .node", timeout=20_000)
        assert node(page, "slip_guard").count() == 1
        page.locator("#back").click()
        page.wait_for_selector("#campaign", timeout=20_000)
        (campaign_folder / "logs" / "seed_1.jsonl").write_text("not a run log\n")
        page.goto(server.url + "?episode=1")  # a broken episode log: its error, on the page
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        assert "seed_1.jsonl:1: not a JSON line" in page.locator("#outcome").inner_text()
        (campaign_folder / "logs" / "seed_1.jsonl").unlink()
    assert page.errors == []


def test_eval_logs_writes_each_episodes_run_log(tmp_path, monkeypatch):
    from bt_assembly import campaign

    seen = {}

    def fake(tree, seed, **options):
        seen[seed] = options.get("log_path")
        raise RuntimeError("stop here")

    monkeypatch.setattr(campaign, "run_episode", fake)
    with pytest.raises(RuntimeError, match="stop here"):
        campaign._episode_dict("t.yaml", 7, {"log_dir": str(tmp_path / "logs")})
    assert seen == {7: tmp_path / "logs" / "seed_7.jsonl"}
    assert campaign.episode_log(tmp_path, 7) == seen[7]


def test_an_episode_writes_its_run_log(tmp_path):
    from bt_assembly.episode import run_episode

    path = tmp_path / "seed_3.jsonl"
    result = run_episode(REPO / "trees" / "assembly.yaml", 3,
                         max_ticks=30, log_path=path)
    run = load_run(path)
    assert result.outcome == "TICK_LIMIT" and len(run["ticks"]) == 30
    assert run["end"]["outcome"] == "TICK_LIMIT" and run["header"]["seed"] == 3


def test_frames_beside_the_log_are_served_by_name_and_shown_at_their_tick(page, run_log,
                                                                          tmp_path):
    from PIL import Image

    from bt_assembly.runlog import frame_name, frames_folder

    log = tmp_path / "run.jsonl"
    shutil.copy(run_log, log)
    folder = frames_folder(log)
    folder.mkdir()
    for tick in (0, 4):
        for camera, colour in (("overview", (200, 0, 0)), ("wrist", (0, 0, 200))):
            Image.new("RGB", (16, 12), colour).save(folder / frame_name(tick, camera))
    (folder / "notes.txt").write_text("not a frame")
    with ViewerServer(log) as server:
        run = json.loads(get(server.url, "/api/run")[1])
        assert [tick for tick, _ in run["frames"]] == [0, 4]
        status, body = get(server.url, "/frames/" + frame_name(4, "wrist"))
        assert status == 200 and body.startswith(b"\x89PNG")
        for path in ("/frames/notes.txt", "/frames/../run.jsonl", "/frames/",
                     "/frames/tick_000009_wrist.png"):
            assert get(server.url, path)[0] == 404, path
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        page.evaluate("window.viewer.show(5)")
        assert page.locator("#cameras").is_visible()
        assert page.locator("#frame-wrist").get_attribute("src") == \
            "/frames/" + frame_name(4, "wrist")
        page.evaluate("window.viewer.show(2)")
        assert page.locator("#frame-overview").get_attribute("src") == \
            "/frames/" + frame_name(0, "overview")
    assert page.errors == []


def test_the_next_tick_button_steps_a_run(page, registry):
    import queue
    import threading

    from bt_assembly.runner import Runner
    from bt_assembly.tree.loader import load_tree_text
    from bt_assembly.viewer.server import LiveRun

    spec = load_tree_text("version: 1\nroot: {wait: {ticks: 3}}\n", registry)
    answers: queue.Queue[str] = queue.Queue()
    live = LiveRun(answers)
    ticks = []

    def step(record):  # what run --step does with the queue: wait for an answer
        ticks.append(record["tick"])
        answers.get(timeout=20)

    runner = Runner(spec, registry, observers=[live])
    thread = threading.Thread(target=runner.run, args=(10,), kwargs={"step": step})
    with ViewerServer(live=live) as server:
        thread.start()
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        button = page.locator("#next-tick")
        assert button.is_visible() and ticks == [0]
        connection = http.client.HTTPConnection("127.0.0.1", int(server.url.rsplit(":", 1)[1]
                                                                  .rstrip("/")), timeout=10)
        connection.request("POST", "/api/next?token=guessed")
        assert connection.getresponse().status == 403 and ticks == [0]
        for expected in ([0, 1], [0, 1, 2]):
            button.click()
            page.wait_for_function(f"document.body.dataset.tick == '{expected[-1]}'",
                                   timeout=20_000)
            assert ticks == expected
        button.click()
        thread.join(timeout=20)
        page.wait_for_function("document.getElementById('outcome').textContent"
                               ".startsWith('outcome:')", timeout=20_000)
    assert page.errors == []


@pytest.fixture
def broken_log(run_log, tmp_path) -> Path:
    """The run log torn after its 12th line, as a crash in mid-write leaves one."""
    lines = run_log.read_text().splitlines(keepends=True)
    path = tmp_path / "broken.jsonl"
    path.write_text("".join(lines[:12]) + lines[12][: len(lines[12]) // 2] + "\n")
    return path


def test_a_broken_log_keeps_the_ticks_before_the_break(broken_log, monkeypatch, capsys):
    from bt_assembly.cli.main import main

    run = load_run(broken_log)
    assert len(run["ticks"]) == 11 and run["end"] is None
    assert run["problem"].startswith(f"{broken_log}:13: not a JSON line")
    monkeypatch.setattr(ViewerServer, "serve", lambda self: None)
    assert main(["view", str(broken_log)]) == 0
    err = capsys.readouterr().err
    assert f"{broken_log}:13: not a JSON line" in err and "shows the 11 ticks before it" in err


def test_a_campaign_folder_is_viewed_from_the_command_line(campaign_folder, monkeypatch,
                                                           capsys):
    from bt_assembly.cli.main import main

    monkeypatch.setattr(ViewerServer, "serve", lambda self: None)
    assert main(["view", str(campaign_folder)]) == 0
    assert capsys.readouterr().out.startswith("bt-assembly viewer: http://127.0.0.1:")


def test_the_page_says_where_a_broken_log_breaks(page, broken_log):
    with ViewerServer(broken_log) as server:
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        shown = page.locator("#outcome").inner_text()
        assert shown.startswith(f"broken log: {broken_log}:13: not a JSON line")
        assert shown.endswith("showing the 11 ticks before it")
        assert node(page, "slip_guard").count() == 1
    assert page.errors == []


def test_the_plot_shows_force_slip_and_motion_with_one_cursor(page, run_log, tmp_path):
    # the test cell reports its force only; give each tick the TCP and heavy-object telemetry
    # the assembly world reports, moving 1 cm and 1 mm a tick
    records = [json.loads(line) for line in run_log.read_text().splitlines()]
    for record in records:
        if record.get("type") == "tick":
            record["world"].update(tcp_m=[0.4, 0.01 * record["tick"], 0.2],
                                   heavy_displacement_m=0.001 * record["tick"])
    moving = tmp_path / "moving.jsonl"
    moving.write_text("".join(json.dumps(r) + "\n" for r in records))
    ticks = sum(r.get("type") == "tick" for r in records)
    with ViewerServer(moving) as server:
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        panels = page.locator("#plot .panel").evaluate_all("gs => gs.map(g => g.dataset.panel)")
        assert panels == ["force", "slip", "motion"]
        for line in ("force", "tcp", "heavy"):
            assert page.locator(f"#{line}").get_attribute("data-points") == str(ticks)
        assert int(page.locator("#slip_probability").get_attribute("data-points")) > 2
        assert page.locator("#slip_declared").count() == 1
        assert int(page.locator("#slip_evidence").get_attribute("data-points")) > 2
        label = page.locator('#plot [data-panel="motion"] text').text_content()
        assert label.startswith("travel of the TCP, of the heavy object: 0.00-")
        assert page.locator("#cursor").get_attribute("y2") == "270"
    assert page.errors == []
