"""hysfuzz.tune in a real browser (#29): JupyterLab on 127.0.0.1, notebook 10 run in headless Chromium (Playwright).

The test starts JupyterLab on a free loopback port with a temporary token, a temporary root folder holding a copy
of notebooks/10_tune.ipynb and temporary config, runtime and settings folders; opens the notebook, runs every cell
(the app's ``notebook:run-all-cells`` command), moves the first panel's gamma1 slider with the keyboard and checks
that the MSE shown and the figure changed. A screenshot is saved in the test's tmp folder. Every wait is bounded;
the server (and with it the kernel) is stopped at the end. Without Chromium, JupyterLab, Playwright or ipywidgets
the test skips and says which is missing.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "10_tune.ipynb"
CHROMIUM = next((p for p in (os.environ.get("HYSFUZZ_CHROMIUM"), shutil.which("chromium"),
                             shutil.which("chromium-browser"), "/usr/bin/chromium") if p and Path(p).is_file()), None)


def _missing() -> str | None:
    for mod, pkg in (("jupyterlab", "jupyterlab"), ("playwright.sync_api", "playwright"), ("ipywidgets", "ipywidgets"),
                     ("jupyterlab_widgets", "jupyterlab_widgets")):
        try:
            __import__(mod)
        except ImportError:
            return f"{pkg} is not installed (pip install -e '.[test]')"
    if CHROMIUM is None:
        return "no Chromium found (apt-get install chromium, or set HYSFUZZ_CHROMIUM)"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=_missing() or "")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_up(url: str, proc: subprocess.Popen, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"JupyterLab exited with {proc.returncode}")
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.25)
    raise TimeoutError(f"JupyterLab did not answer {url.split('?')[0]} within {timeout:g} s")


@pytest.fixture
def lab(tmp_path):
    import secrets

    root = tmp_path / "root"
    root.mkdir()
    shutil.copy(NOTEBOOK, root / NOTEBOOK.name)
    port, token = _free_port(), secrets.token_hex(16)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
           "JUPYTER_CONFIG_DIR": str(tmp_path / "config"), "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime"),
           "MPLBACKEND": "module://matplotlib_inline.backend_inline"}
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ServerApp.ip=127.0.0.1",
           f"--ServerApp.port={port}", "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
           f"--ServerApp.root_dir={root}", "--LabApp.expose_app_in_browser=True",
           f"--LabApp.workspaces_dir={tmp_path / 'workspaces'}", f"--LabApp.user_settings_dir={tmp_path / 'settings'}",
           "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
           *(["--allow-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else [])]
    log = open(tmp_path / "jupyterlab.log", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        _wait_up(f"http://127.0.0.1:{port}/api/status?token={token}", proc, 60)
        yield f"http://127.0.0.1:{port}/lab/tree/{NOTEBOOK.name}?token={token}"
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        log.close()


_RUN_ALL = """async () => {
  const app = window.jupyterapp;
  const nb = app.shell.currentWidget;
  await nb.context.ready;
  await nb.sessionContext.ready;
  await app.commands.execute('notebook:run-all-cells');
  return true;
}"""

_DONE = """() => {
  const nb = window.jupyterapp.shell.currentWidget;
  const kernel = nb.sessionContext.session && nb.sessionContext.session.kernel;
  const cells = nb.content.widgets.filter(c => c.model.type === 'code');
  return kernel && kernel.status === 'idle' && cells.every(c => c.model.executionCount !== null);
}"""

_ERRORS = """() => Array.from(document.querySelectorAll(
    '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stderr"]'))
  .map(e => e.innerText).filter(t => t.includes('Error'))"""


def test_notebook_10_in_chromium(lab, tmp_path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu",
                                                                     "--disable-dev-shm-usage"])
        try:
            page = browser.new_page(viewport={"width": 1500, "height": 1100})
            page.set_default_timeout(60_000)
            page.goto(lab)
            page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell.currentWidget && "
                                   "window.jupyterapp.shell.currentWidget.sessionContext", timeout=60_000)
            page.evaluate(_RUN_ALL)
            page.wait_for_function(_DONE, timeout=90_000, polling=250)
            assert page.evaluate(_ERRORS) == []
            panel_mse = page.locator(".hysfuzz-tune-metrics td.now").first
            figure = page.locator("img.hysfuzz-tune-figure").first
            panel_mse.wait_for(timeout=30_000)
            figure.scroll_into_view_if_needed()
            mse0, src0, shot0 = panel_mse.inner_text(), figure.get_attribute("src"), figure.screenshot()
            handle = page.locator(".hysfuzz-tune-gamma1 .noUi-handle").first
            handle.scroll_into_view_if_needed()
            handle.focus()
            for _ in range(10):  # ten steps of 0.01 in log10(gamma1): gamma1 times 10^0.1
                page.keyboard.press("ArrowRight")
            page.wait_for_function(f"() => document.querySelector('.hysfuzz-tune-metrics td.now').innerText "
                                   f"!== {mse0!r}", timeout=30_000, polling=100)
            page.wait_for_function(f"() => document.querySelector('img.hysfuzz-tune-figure').src !== {src0!r}",
                                   timeout=30_000, polling=100)
            page.wait_for_function("() => !document.querySelector('.hysfuzz-tune-status').innerText"
                                   ".includes('running')", timeout=30_000, polling=100)
            mse1, shot1 = panel_mse.inner_text(), figure.screenshot()
            # then a value typed into the slider's readout: the MSE shown is simulate()'s for it
            readout = page.locator(".hysfuzz-tune-gamma1 .widget-readout").first
            readout.click()
            page.keyboard.press("Control+A")
            page.keyboard.type("80")
            page.keyboard.press("Enter")
            page.wait_for_function(f"() => document.querySelector('.hysfuzz-tune-metrics td.now').innerText "
                                   f"!== {mse1!r}", timeout=30_000, polling=100)
            page.wait_for_function("() => !document.querySelector('.hysfuzz-tune-status').innerText"
                                   ".includes('running')", timeout=30_000, polling=100)
            mse2, shown = panel_mse.inner_text(), readout.inner_text()
            k2 = page.locator(".hysfuzz-tune-k1 .widget-readout").first.inner_text()
            checks = page.locator(".hysfuzz-tune-checks").first.inner_text()
            page.screenshot(path=str(tmp_path / "tune_browser.png"), full_page=False)
            figure.screenshot(path=str(tmp_path / "tune_browser_figure.png"))
        finally:
            browser.close()
    assert mse1 != mse0 and shot1 != shot0
    # the front end may put 80 on its slider's grid (steps of 0.01 in log10 from the slider's minimum, 0.35):
    # the value the readout shows is the one the kernel ran, and the MSE shown is simulate()'s for it
    import math

    import hysfuzz

    lo = math.log10(0.35)
    candidates = [80.0, 10 ** (lo + round((math.log10(80.0) - lo) / 0.01) * 0.01), 10 ** round(math.log10(80.0), 2)]
    gamma1 = [g for g in candidates if f"{g:.4g}" == shown]
    assert gamma1, (shown, candidates)
    sc = hysfuzz.examples.example1()
    sc = sc.replace(controllers={**sc.controllers, "iafc": sc.controller("iafc").replace(gamma1=gamma1[0])})
    assert mse2 == f"{hysfuzz.simulate(sc, 'iafc', mode='sampled').mse():.4g}"
    assert "error poles -9.899, -0.101" in checks  # the notebook's k = [10, 1]: no stale value came back
    assert float(k2) == 1.0  # and the slider shows it
