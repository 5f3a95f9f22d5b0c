"""`rig sim`'s report.html in a real browser: Debian's Chromium, headless, driven over the Chrome
DevTools Protocol (websocket-client). The page must load without a console message of level
error or warning and without an exception, every figure of report.md must be an inline SVG that
the browser laid out with a real size and drew (its plot lines present), and a full-page
screenshot is taken (kept in target/interop/report-html.png; docs/report-html.png is one)."""

import base64
import json
import re
import shutil
import struct
import subprocess
import tempfile
import time
import urllib.request

import websocket

from conftest import ROOT


class Cdp:
    """One page of a headless Chromium, spoken to over its DevTools websocket."""

    def __init__(self, profile):
        chromium = shutil.which("chromium")
        assert chromium, "Debian's chromium is not installed (scripts/test.sh installs it)"
        self.proc = subprocess.Popen(
            [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
             "--remote-debugging-port=0", f"--user-data-dir={profile}", "--window-size=1200,900",
             "about:blank"],
            stderr=subprocess.PIPE, text=True,
        )
        port = None
        deadline = time.time() + 60
        while port is None and time.time() < deadline:
            line = self.proc.stderr.readline()
            m = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
            if m:
                port = int(m.group(1))
        assert port, "chromium did not open its DevTools port within 60 s"
        pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list"))
        page = next(p for p in pages if p["type"] == "page")
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=60)
        self.next_id = 0
        self.events = []

    def call(self, method, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                assert "error" not in msg, msg
                return msg["result"]
            self.events.append(msg)

    def wait_for(self, method):
        for e in self.events:
            if e.get("method") == method:
                return e
        while True:
            msg = json.loads(self.ws.recv())
            self.events.append(msg)
            if msg.get("method") == method:
                return msg

    def close(self):
        self.ws.close()
        self.proc.terminate()
        self.proc.wait(timeout=30)


def test_report_html_renders_in_chromium(sim_out):
    report_dir = sim_out
    md = (report_dir / "report.md").read_text()
    figures_in_md = re.findall(r"!\[[^\]]*\]\(([^)]+\.svg)\)", md)
    assert len(figures_in_md) >= 7, figures_in_md
    with tempfile.TemporaryDirectory() as profile:
        cdp = Cdp(profile)
        try:
            for domain in ("Page", "Runtime", "Log"):
                cdp.call(f"{domain}.enable")
            cdp.call("Page.navigate", url=(report_dir / "report.html").as_uri())
            cdp.wait_for("Page.loadEventFired")
            figures = cdp.call(
                "Runtime.evaluate",
                returnByValue=True,
                expression="""[...document.querySelectorAll('figure')].map(f => {
                    const s = f.querySelector('svg'); const r = s ? s.getBoundingClientRect() : {width: 0, height: 0};
                    return {file: f.dataset.figure, width: r.width, height: r.height,
                            marks: s ? s.querySelectorAll('polyline, path, circle, line').length : 0}; })""",
            )["result"]["value"]
            counts = cdp.call(
                "Runtime.evaluate",
                returnByValue=True,
                expression="({img: document.images.length, tables: document.querySelectorAll('table').length,"
                           " scripts: document.scripts.length, title: document.title})",
            )["result"]["value"]
            metrics = cdp.call("Page.getLayoutMetrics")["cssContentSize"]
            shot = cdp.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                            clip={"x": 0, "y": 0, "width": metrics["width"], "height": metrics["height"], "scale": 1})
        finally:
            cdp.close()
    problems = [e for e in cdp.events if e.get("method") == "Runtime.exceptionThrown"
                or (e.get("method") == "Runtime.consoleAPICalled" and e["params"]["type"] in ("error", "warning", "assert"))
                or (e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] in ("error", "warning"))]
    assert not problems, problems
    assert [f["file"] for f in figures] == figures_in_md, (figures, figures_in_md)
    for f in figures:
        assert f["width"] > 200 and f["height"] > 150 and f["marks"] > 0, f
    assert counts["img"] == 0 and counts["scripts"] == 0 and counts["tables"] >= 3, counts
    assert counts["title"] == "railrig ride-comfort report", counts
    png = base64.b64decode(shot["data"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])
    assert width >= 1000 and height >= 3000, (width, height)
    keep = ROOT / "target" / "interop"
    keep.mkdir(parents=True, exist_ok=True)
    (keep / "report-html.png").write_bytes(png)
    sizes = ", ".join("%s %.0fx%.0f" % (f["file"], f["width"], f["height"]) for f in figures[:3])
    print(f"report.html in Chromium: {len(figures)} figures drawn ({sizes}, ...), "
          f"{counts['tables']} tables, no console error; screenshot {width}x{height} px, {len(png)} bytes")
