"""Check the built documentation in headless Chromium: pages render, equations typeset, figures load, links resolve.

    python scripts/docs_browser_check.py docs/_build/html --screenshots docs/_build/screenshots

For the index, one API page and one gallery page it

* loads the page in headless Chromium (the Debian package ``chromium``) with the network off except for local
  files, lets the scripts run (``--virtual-time-budget``) and fails on any console error or warning — a script that
  throws, a file that does not load (``net::ERR_FILE_NOT_FOUND``);
* on a page with math, counts the equations MathJax typeset (``mjx-container``) and fails on none or on a TeX error
  (``mjx-merror``); on the gallery page, requires the example's figures, each a PNG that exists;
* saves a screenshot of each page.

Over every HTML file of the build it then checks that each local link (``href``/``src`` without a scheme) names a
file that exists (a broken internal reference). Exit status 0 when everything passes, 1 otherwise (each failure is
one line), 2 when Chromium is missing.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from urllib.parse import unquote, urlsplit

PAGES = {
    "index": "index.html",
    "api": "api/generated/robots.FrictionParams.html",
    "example": "gallery/plot_05_frequency_domain_ilc.html",
}
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
CONSOLE = re.compile(r":(ERROR|WARNING):CONSOLE[^\]]*\]\s*(.*)")
LINK = re.compile(r"""(?:href|src)\s*=\s*["']([^"']+)["']""")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def chromium() -> str | None:
    """Path of the Chromium binary, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(binary: str, args: list[str], profile: str) -> subprocess.CompletedProcess:
    return subprocess.run([binary, *FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
                           "--virtual-time-budget=20000", *args], capture_output=True, text=True, timeout=180)


def check_page(binary: str, html: Path, label: str, rel: str, shots: Path) -> list[str]:
    """Render one page: console, equations, figures; write ``shots/<label>.png``. Returns the failures."""
    page = html / rel
    if not page.is_file():
        return [f"{label}: {rel} was not built"]
    url = page.resolve().as_uri()
    failures = []
    with tempfile.TemporaryDirectory() as profile:
        dom = _run(binary, ["--dump-dom", url], profile)
    if dom.returncode != 0:
        return [f"{label}: chromium exited with {dom.returncode}: {dom.stderr.strip()[-300:]}"]
    failures += [f"{label}: console {m.group(1).lower()}: {m.group(2)[:300]}"
                 for m in map(CONSOLE.search, dom.stderr.splitlines()) if m]
    source = page.read_text(encoding="utf-8")
    text = dom.stdout
    if "math notranslate" in source or 'class="math' in source:
        typeset = text.count("<mjx-container")
        if typeset == 0:
            failures.append(f"{label}: the page has math but MathJax typeset none of it")
        if "mjx-merror" in text:
            failures.append(f"{label}: MathJax reports a TeX error")
        print(f"{label}: {typeset} equations typeset")
    if label == "example":
        figures = re.findall(r'<img[^>]+src="([^"]+sphx_glr_[^"]+\.png)"', text)
        if not figures:
            failures.append(f"{label}: no figure of the example on the page")
        for src in figures:
            f = (page.parent / unquote(src)).resolve()
            if not f.is_file() or f.read_bytes()[:8] != PNG_MAGIC:
                failures.append(f"{label}: figure {src} is not a PNG on disk")
        print(f"{label}: {len(figures)} figures")
    shots.mkdir(parents=True, exist_ok=True)
    shot = shots / f"{label}.png"
    with tempfile.TemporaryDirectory() as profile:
        res = _run(binary, [f"--screenshot={shot}", "--window-size=1280,1800", "--hide-scrollbars", url], profile)
    if res.returncode != 0 or not shot.is_file() or shot.read_bytes()[:8] != PNG_MAGIC:
        failures.append(f"{label}: no screenshot ({res.stderr.strip()[-200:]})")
    else:
        print(f"{label}: screenshot {shot}")
    return failures


def broken_links(html: Path) -> list[str]:
    """Every local ``href``/``src`` of every built page that names no existing file."""
    broken = []
    for page in sorted(p for p in html.rglob("*.html") if "_static" not in p.relative_to(html).parts):
        for target in LINK.findall(page.read_text(encoding="utf-8", errors="replace")):
            parts = urlsplit(target)
            if parts.scheme or parts.netloc or not parts.path or target.startswith(("#", "mailto:")):
                continue
            if not (page.parent / unquote(parts.path)).exists():
                broken.append(f"broken link in {page.relative_to(html)}: {target}")
    return broken


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("html", type=Path, help="the built site (docs/_build/html)")
    parser.add_argument("--screenshots", type=Path, default=Path("docs/_build/screenshots"),
                        help="folder for the screenshots (default %(default)s)")
    args = parser.parse_args(argv)
    binary = chromium()
    if binary is None:
        print("chromium not found: apt-get install -y chromium (make docs-check installs it)", file=sys.stderr)
        return 2
    failures = []
    for label, rel in PAGES.items():
        failures += check_page(binary, args.html, label, rel, args.screenshots)
    links = broken_links(args.html)
    print(f"links: {sum(1 for _ in args.html.rglob('*.html'))} pages checked, {len(links)} broken")
    failures += links
    for f in failures:
        print(f"FAIL {f}", file=sys.stderr)
    print(f"docs browser check: {len(PAGES)} pages, {len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
