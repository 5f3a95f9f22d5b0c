"""A terminal screen as a PNG: tmux `capture-pane -p -e` text (SGR colours) to HTML, rendered by
headless Chromium (Debian's package). Used for docs/monitor.png from the vcan monitor case.

Usage: ansi_screenshot.py SCREEN.ansi OUT.png [COLUMNS ROWS]
"""
import html
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PALETTE = ["#1e1e1e", "#cd3131", "#0dbc79", "#e5e510", "#2472c8", "#bc3fbc", "#11a8cd", "#e5e5e5",
           "#666666", "#f14c4c", "#23d18b", "#f5f543", "#3b8eea", "#d670d6", "#29b8db", "#ffffff"]
FG, BG = "#d4d4d4", "#1e1e1e"


def xterm256(n):
    if n < 16:
        return PALETTE[n]
    if n < 232:
        n -= 16
        levels = [0, 95, 135, 175, 215, 255]
        return "#%02x%02x%02x" % (levels[n // 36], levels[(n // 6) % 6], levels[n % 6])
    g = 8 + 10 * (n - 232)
    return "#%02x%02x%02x" % (g, g, g)


def to_html(text):
    state = {"fg": None, "bg": None, "bold": False, "ul": False, "rev": False}
    out = []

    def apply(params):
        p = [int(x) if x else 0 for x in params.split(";")] if params else [0]
        i = 0
        while i < len(p):
            c = p[i]
            if c == 0:
                state.update(fg=None, bg=None, bold=False, ul=False, rev=False)
            elif c == 1:
                state["bold"] = True
            elif c == 4:
                state["ul"] = True
            elif c == 7:
                state["rev"] = True
            elif c == 22:
                state["bold"] = False
            elif c == 24:
                state["ul"] = False
            elif c == 27:
                state["rev"] = False
            elif 30 <= c <= 37:
                state["fg"] = PALETTE[c - 30]
            elif 90 <= c <= 97:
                state["fg"] = PALETTE[c - 90 + 8]
            elif 40 <= c <= 47:
                state["bg"] = PALETTE[c - 40]
            elif 100 <= c <= 107:
                state["bg"] = PALETTE[c - 100 + 8]
            elif c == 39:
                state["fg"] = None
            elif c == 49:
                state["bg"] = None
            elif c in (38, 48) and i + 1 < len(p):
                key = "fg" if c == 38 else "bg"
                if p[i + 1] == 5 and i + 2 < len(p):
                    state[key] = xterm256(p[i + 2]); i += 2
                elif p[i + 1] == 2 and i + 4 < len(p):
                    state[key] = "#%02x%02x%02x" % tuple(p[i + 2:i + 5]); i += 4
            i += 1

    def span(chunk):
        if not chunk:
            return
        fg, bg = state["fg"] or FG, state["bg"] or BG
        if state["rev"]:
            fg, bg = bg, fg
        style = f"color:{fg};background:{bg}"
        if state["bold"]:
            style += ";font-weight:bold"
        if state["ul"]:
            style += ";text-decoration:underline"
        out.append(f'<span style="{style}">{html.escape(chunk)}</span>')

    pos = 0
    for m in re.finditer(r"\x1b\[([0-9;]*)m", text):
        span(text[pos:m.start()])
        apply(m.group(1))
        pos = m.end()
    span(text[pos:])
    return "".join(out)


def main():
    src, dst = Path(sys.argv[1]), Path(sys.argv[2]).resolve()
    cols, rows = (int(sys.argv[3]), int(sys.argv[4])) if len(sys.argv) > 4 else (200, 50)
    body = to_html(src.read_text(encoding="utf-8"))
    page = (f'<!doctype html><meta charset="utf-8"><body style="margin:0;background:{BG}">'
            f'<pre style="margin:8px;font:13px/1.25 \'DejaVu Sans Mono\',monospace;color:{FG}">{body}</pre>')
    chromium = shutil.which("chromium")
    assert chromium, "Debian's chromium is not installed"
    with tempfile.TemporaryDirectory() as d:
        page_path = Path(d) / "screen.html"
        page_path.write_text(page, encoding="utf-8")
        width, height = int(cols * 7.9) + 16, int(rows * 16.25) + 16
        subprocess.run([chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                        f"--user-data-dir={d}/profile", f"--window-size={width},{height}", "--hide-scrollbars",
                        f"--screenshot={dst}", page_path.as_uri()],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)
    assert dst.stat().st_size > 1000, f"{dst}: no screenshot"
    print(f"{dst} ({width}x{height})")


if __name__ == "__main__":
    main()
