"""Screenshots of the MLflow dashboard of a small tracked sweep, taken in a real headless Chromium.

    .venv/bin/python experiments/dashboard/screenshots.py [--out docs/images] [--work DIR]

1. Makes a fresh SQLite store in a temp dir (or --work) and runs into it the paper example's
   4-job sweep (two X0 centres x two horizon caps, plots off) and two single runs with plots on, one
   with the default composition (auto, decided by the time-triggered one) and one event-triggered
   (`composition=event`).
2. Adds to the experiment a copy of the shared view nnltl gives every experiment it creates (`nnltl`: the
   verdict, why and formula columns), filtered by `params.verdict = 'not_verified'` (key `not_verified`).
3. Starts `mlflow ui` on a free port, waits until it answers, and drives Chromium (headless, over
   the Chrome DevTools Protocol, with aiohttp's websocket client) with a fresh profile (no choice of
   the browser's remembered) through seven pages, waiting for each page's own content (a run name, an
   artifact's text, a loaded image) before each shot: runs_table.png (the runs table as it opens,
   default columns), runs_view.png (the `nnltl` view), runs_filtered.png, child_run.png,
   parent_summary.png, parent_verdict_map.png, run_plot.png.

Every URL carries `workflowType=machine_learning`: MLflow 3.18 chooses its GenAI or its model-training
pages from that parameter or from the browser's "GenAI / Model training" switch (default GenAI), not from
the experiment's kind. Needs /usr/bin/chromium (Debian: apt-get install chromium). Exit status 1 if a
page never shows its content; the PNGs taken so far are kept.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
WIDTH, HEIGHT = 1400, 900
EXPERIMENT = "paper_example"
VIEW_KEY = "nnltl"  # the shared view the tracker adds to every experiment it creates
FAILING_KEY = "not_verified"
ML = "workflowType=machine_learning"


def log(msg: str) -> None:
    print(f"[screenshots] {msg}", flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_nnltl(args: list[str], logfile: Path) -> None:
    """One `python -m nnltl ...` into the temp store; its console goes to logfile."""
    t0 = time.perf_counter()
    with open(logfile, "w") as out:
        proc = subprocess.run([sys.executable, "-m", "nnltl", *args], cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    if proc.returncode:
        sys.exit(f"python -m nnltl {' '.join(args)} failed ({proc.returncode}); see {logfile}")
    log(f"{logfile.stem}: {time.perf_counter() - t0:.1f} s")


def make_runs(work: Path, uri: str) -> None:
    run_nnltl(
        [
            "-m",
            f"+experiment={EXPERIMENT}",
            "spec.initial_set.center=[0,0],[0.4,0.2]",
            "horizon_cap=2,20",
            "plots.enabled=false",
            "validation.samples=200",
            f"tracking.uri={uri}",
            f"hydra.sweep.dir={work / 'sweep'}",
        ],
        work / "sweep.log",
    )
    # the default (auto, decided by time here) last: the newest, at the table's top
    for composition in ("event", "auto"):
        run_nnltl(
            [
                f"+experiment={EXPERIMENT}",
                *(["composition=event"] if composition == "event" else []),
                f"tracking.uri={uri}",
                f"hydra.run.dir={work / composition}",
            ],
            work / f"{composition}.log",
        )


def find_runs(uri: str) -> dict[str, str]:
    """Experiment id, the sweep's parent run, a child run (a failing one if any), the single run decided by time
    and its first edge plot; adds the filtered view (FAILING_KEY)."""
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(EXPERIMENT)
    runs = client.search_runs([exp.experiment_id], max_results=100)
    parent = next(r for r in runs if r.data.tags.get("sweep") == "parent")
    children = sorted(
        (r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id), key=lambda r: r.info.run_name
    )
    child = next((r for r in children if r.data.params.get("verdict") == "not_verified"), children[0])
    single = next(
        r
        for r in runs
        if r.data.tags.get("sweep") != "parent"
        and "mlflow.parentRunId" not in r.data.tags
        and r.data.params.get("decided_by") == "time"
    )
    plots = [f.path for f in client.list_artifacts(single.info.run_id, "plots") if f.path.endswith(".png")]
    edge_plots = [p for p in plots if "/edge" in p]
    ids = {
        "experiment": exp.experiment_id,
        "parent": parent.info.run_id,
        "parent_name": parent.info.run_name,
        "child": child.info.run_id,
        "child_name": child.info.run_name,
        "single": single.info.run_id,
        "plot": (edge_plots or plots)[0],
    }
    view = json.loads(exp.tags[f"mlflow.sharedViewState.{VIEW_KEY}"])  # URL filters would switch a shared view off
    failing = {**view, "searchFilter": "params.verdict = 'not_verified'"}
    client.set_experiment_tag(exp.experiment_id, f"mlflow.sharedViewState.{FAILING_KEY}", json.dumps(failing))
    return ids


def start_ui(uri: str, work: Path, port: int) -> subprocess.Popen:
    with open(work / "mlflow_ui.log", "w") as out:  # the child writes to its own copy of the descriptor
        proc = subprocess.Popen(
            [
                str(Path(sys.executable).parent / "mlflow"),
                "ui",
                "--backend-store-uri",
                uri,
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--workers",
                "1",
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 240:
        if proc.poll() is not None:
            sys.exit(f"mlflow ui exited ({proc.returncode}); see {work / 'mlflow_ui.log'}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2) as r:
                if r.status == 200:
                    log(f"mlflow ui answers on port {port} after {time.perf_counter() - t0:.1f} s")
                    return proc
        except OSError:
            pass
        time.sleep(1)
    stop(proc)
    sys.exit("mlflow ui did not answer within 240 s")


def start_chromium(work: Path) -> tuple[subprocess.Popen, int]:
    profile = work / "chromium-profile"
    shutil.rmtree(profile, ignore_errors=True)
    with open(work / "chromium.log", "w") as log:  # the child writes to its own copy of the descriptor
        proc = subprocess.Popen(
            [
                CHROMIUM,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-dev-shm-usage",
                f"--user-data-dir={profile}",
                f"--window-size={WIDTH},{HEIGHT}",
                "--remote-debugging-port=0",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=log,
            start_new_session=True,
        )
    port_file = profile / "DevToolsActivePort"
    for _ in range(300):
        if port_file.exists() and port_file.read_text().strip():
            return proc, int(port_file.read_text().split()[0])
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    stop(proc)
    sys.exit(f"chromium did not open its DevTools port; see {work / 'chromium.log'}")


def stop(proc: subprocess.Popen) -> None:
    """End a process this script started (and its own children: it leads its own session)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=15)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)


class Page:
    """A minimal Chrome DevTools Protocol client for one tab."""

    def __init__(self, ws) -> None:
        self.ws = ws
        self.next_id = 0

    async def call(self, method: str, **params):
        self.next_id += 1
        await self.ws.send_json({"id": self.next_id, "method": method, "params": params})
        while True:
            msg = await self.ws.receive_json(timeout=60)
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    async def js(self, expression: str):
        result = await self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        return result.get("result", {}).get("value")

    async def wait_for(self, expression: str, timeout: float) -> bool:
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < timeout:
            if await self.js(f"(() => {{ try {{ return !!({expression}); }} catch (e) {{ return false; }} }})()"):
                return True
            await asyncio.sleep(0.5)
        return False


def text_has(*words: str) -> str:
    return " && ".join(f"document.body.innerText.includes({json.dumps(w)})" for w in words)


IMAGE_LOADED = "[...document.images].some(i => i.complete && i.naturalWidth > 300)"  # the artifact, not an icon
# The runs table: expand the sweep's parent row (the "+" expander beside its name) to show its jobs.
EXPAND_PARENT = """(() => {
  const row = [...document.querySelectorAll('[role="row"]')].find(r => r.innerText.includes('sweep'));
  const button = row && row.querySelector('[role="button"], button');
  if (button) { button.click(); return true; } return false; })()"""
CLOSE_ASSISTANT = """(() => {
  const b = document.querySelector('[data-component-id="mlflow.assistant.chat_panel.close"], [aria-label="Close"]');
  if (b) { b.click(); return true; } return false; })()"""


def shots(base: str, ids: dict[str, str]) -> list[dict]:
    exp = f"{base}/#/experiments/{ids['experiment']}"
    return [
        {
            "file": "runs_table.png",
            "url": f"{exp}/runs?{ML}",
            "ready": text_has(ids["parent_name"], "\u2713 \u00b7 F l2", "\u2713 \u00b7 event"),
            "action": EXPAND_PARENT,
            "after": text_has("horizon_cap=2 \u00b7", "horizon_cap=20 \u00b7"),
        },
        {
            "file": "runs_view.png",
            "url": f"{exp}/runs?{ML}&viewStateShareKey={VIEW_KEY}",
            "ready": text_has(ids["parent_name"], "spec.formula", "F l2 & (!l2 U l1)"),
            "action": EXPAND_PARENT,
            "after": text_has("horizon_cap=2 \u00b7", "horizon_cap=20 \u00b7", "undecided"),
        },
        {
            "file": "runs_filtered.png",
            "url": f"{exp}/runs?{ML}&viewStateShareKey={FAILING_KEY}",
            "ready": text_has(ids["parent_name"], "matching runs"),
            "action": EXPAND_PARENT,
            "after": text_has(
                "center=[0,0] \u00b7 horizon_cap=2 \u00b7", "center=[0.4,0.2] \u00b7 horizon_cap=2 \u00b7"
            )
            + " && !document.body.innerText.includes('horizon_cap=20')",
        },
        {
            "file": "child_run.png",
            "url": f"{exp}/runs/{ids['child']}?{ML}",
            "ready": text_has(ids["child_name"], "Parameters", "Metrics", "not_verified", "undecided"),
        },
        {
            "file": "parent_summary.png",
            "url": f"{exp}/runs/{ids['parent']}/artifacts/summary.md?{ML}",
            "ready": text_has("summary.md", "verdict_map.png", "not_verified"),
        },
        {
            "file": "parent_verdict_map.png",
            "url": f"{exp}/runs/{ids['parent']}/artifacts/verdict_map.png?{ML}",
            "ready": IMAGE_LOADED,
        },
        {
            "file": "run_plot.png",
            "url": f"{exp}/runs/{ids['single']}/artifacts/{ids['plot']}?{ML}",
            "ready": IMAGE_LOADED,
        },
    ]


async def take(devtools_port: int, base: str, ids: dict[str, str], out: Path, timeout: float) -> list[str]:
    import aiohttp

    failed = []
    async with aiohttp.ClientSession() as http:
        async with http.get(f"http://127.0.0.1:{devtools_port}/json/list") as r:
            target = next(t for t in await r.json() if t["type"] == "page")
        async with http.ws_connect(target["webSocketDebuggerUrl"], max_msg_size=0) as ws:
            page = Page(ws)
            await page.call(
                "Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1, mobile=False
            )
            # The assistant panel closed, as a user would leave it (the pages' kind is the URL's workflowType).
            await page.call(
                "Page.addScriptToEvaluateOnNewDocument",
                source="""
                localStorage.setItem('mlflow.assistant.panelOpen_v1', 'false');
                localStorage.setItem('mlflow.assistant.fab.autoOpenedOnFirstLoad_v1', 'true');""",
            )
            for shot in shots(base, ids):
                t0 = time.perf_counter()
                await page.call("Page.navigate", url="about:blank")
                await page.call("Page.navigate", url=shot["url"])
                ok = await page.wait_for(shot["ready"], timeout)
                if ok and shot.get("action"):
                    await asyncio.sleep(1.0)
                    clicked = await page.js(shot["action"])
                    ok = bool(clicked) and await page.wait_for(shot["after"], timeout)
                await page.js(CLOSE_ASSISTANT)
                await asyncio.sleep(1.5)  # let the last requests paint (charts, fonts)
                png = base64.b64decode((await page.call("Page.captureScreenshot", format="png"))["data"])
                (out / shot["file"]).write_bytes(png)
                log(
                    f"{shot['file']}: {'ok' if ok else 'CONTENT NOT SHOWN'} in {time.perf_counter() - t0:.1f} s, "
                    f"{len(png) // 1024} KB  ({shot['url']})"
                )
                if not ok:
                    failed.append(shot["file"])
    return failed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images", help="where the PNGs go")
    ap.add_argument("--work", type=Path, default=None, help="temp dir for the store, sweep and logs (default: new)")
    ap.add_argument("--timeout", type=float, default=90.0, help="seconds to wait for each page's content")
    ap.add_argument("--reuse", action="store_true", help="keep the runs already in --work (no new sweep)")
    args = ap.parse_args()
    if not Path(CHROMIUM).exists():
        sys.exit(f"no {CHROMIUM} (Debian: apt-get install chromium)")
    work = (args.work or Path(tempfile.mkdtemp(prefix="nnltl-dashboard-"))).resolve()
    work.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    log(f"work dir {work}")
    uri = f"sqlite:///{work / 'mlflow.db'}"
    if not (args.reuse and (work / "mlflow.db").exists()):
        make_runs(work, uri)
    ids = find_runs(uri)
    port = free_port()
    ui = start_ui(uri, work, port)
    chromium = None
    try:
        chromium, devtools_port = start_chromium(work)
        failed = asyncio.run(take(devtools_port, f"http://127.0.0.1:{port}", ids, args.out, args.timeout))
    finally:
        if chromium is not None:
            stop(chromium)
        stop(ui)
    if failed:
        log(f"pages that never showed their content: {', '.join(failed)}")
        return 1
    log(f"screenshots in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
