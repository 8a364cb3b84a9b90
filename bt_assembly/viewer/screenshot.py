"""Screenshot the viewer of a run log at its first slip declaration (the README's picture).

``python -m bt_assembly.viewer.screenshot LOG OUT.png`` (``make pictures``) serves ``LOG``,
opens it in headless Chromium (Debian's ``chromium``, driven by Playwright: no browser
download), jumps to the first slip declaration (else the last tick), selects the slip guard and
writes the page. Needs the dev dependency ``playwright`` and ``chromium`` on the PATH.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from .server import ViewerServer

#: Chromium's flags for a closed network (no background connections) as root.
CHROMIUM_ARGS = ("--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run")


def screenshot(log: str | Path, out: str | Path, width: int = 1900, height: int = 950) -> Path:
    """Write ``out``, a PNG of the viewer of ``log``.

    Raises:
        RuntimeError: no Chromium on the PATH.
    """
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise RuntimeError("no chromium on the PATH (apt-get install chromium)")
    with ViewerServer(log) as server, sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=list(CHROMIUM_ARGS))
        page = browser.new_page(viewport={"width": width, "height": height})
        page.goto(server.url)
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        slip = page.locator(".mark[data-kinds~=slip]")
        if slip.count():
            slip.first.click()
            guard = page.locator('.node[data-path$="/slip_guard"]')
            if guard.count():
                guard.first.click()
        else:
            page.evaluate("window.viewer.show(window.viewer.ticks.length - 1)")
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(out), full_page=True)
        browser.close()
    return Path(out)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m bt_assembly.viewer.screenshot LOG OUT.png")
    print(f"wrote {screenshot(sys.argv[1], sys.argv[2])}")
