"""A campaign on a Ray cluster gives the same per-episode results as on local processes.

Starts a Ray head on 127.0.0.1 (skipped when Ray, the optional ``ray`` extra, is missing);
slow (``make test-slow``): a Ray head takes 10-30 s to start."""

from __future__ import annotations

import os
import secrets
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from bt_assembly.campaign import Campaign, run_campaign
from bt_assembly.resources import builtin_trees

ray = pytest.importorskip("ray")

#: What may differ between engines: wall-clock times.
VOLATILE = {"wall_s"}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head(tmp_path_factory):
    ray_cli = Path(sys.executable).with_name("ray")
    if not ray_cli.exists():
        ray_cli = Path(shutil.which("ray") or "ray")
    port = _free_port()
    temp = tmp_path_factory.mktemp("ray")
    # Ray (2.61 here) starts local clusters with token authentication: the head and this
    # process (the campaign's ray.init) share a fresh token
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
        env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
        start = [str(ray_cli), "start", "--head", "--node-ip-address", "127.0.0.1",
                 "--port", str(port), "--num-cpus", "2", "--include-dashboard", "false",
                 "--temp-dir", str(temp), "--disable-usage-stats"]
        started = subprocess.run(start, env=env, capture_output=True, text=True, timeout=180)
        if started.returncode != 0:
            pytest.fail(f"ray start failed: {started.stdout}{started.stderr}")
        yield f"127.0.0.1:{port}"
        ray.shutdown()
        subprocess.run([str(ray_cli), "stop", "--force"], env=env, capture_output=True,
                       timeout=120)

@pytest.mark.slow
def test_ray_and_local_engines_agree_episode_by_episode(ray_head, tmp_path):
    campaign = Campaign(str(builtin_trees()["assembly_oracle"]), seed=40, episodes=2)
    local = run_campaign(campaign, tmp_path / "local", workers=1)
    on_ray = run_campaign(campaign, tmp_path / "ray", engine="ray", address=ray_head)
    assert on_ray["episodes"] == local["episodes"] == 2

    def episodes(folder):
        import json

        lines = (folder / "episodes.jsonl").read_text().splitlines()[1:]
        return sorted(({k: v for k, v in json.loads(x).items() if k not in VOLATILE}
                       for x in lines), key=lambda e: e["seed"])

    assert episodes(tmp_path / "ray") == episodes(tmp_path / "local")
