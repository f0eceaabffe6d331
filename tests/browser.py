"""The report in a real browser: headless Chromium (Debian's ``chromium``) loads a copy of the
page with a probe script placed first in ``<head>``; the probe records console errors and
uncaught exceptions, and after ``load`` writes every image's natural size and every resource
the page fetched into the DOM, which ``--dump-dom`` prints."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# flags that keep Chromium's own background traffic off a closed network (and root-safe)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]

PROBE = """<script>
(function () {
  var errors = [];
  var keep = console.error;
  console.error = function () { errors.push(Array.prototype.join.call(arguments, ' ')); keep.apply(console, arguments); };
  window.addEventListener('error', function (e) {
    errors.push(e.message ? 'uncaught: ' + e.message : 'failed to load: ' + ((e.target && (e.target.src || e.target.href)) || '?'));
  }, true);
  window.addEventListener('load', function () {
    var images = Array.prototype.map.call(document.images, function (i) {
      return {src: i.src.slice(0, 40), width: i.naturalWidth, height: i.naturalHeight, alt: i.alt};
    });
    var resources = performance.getEntriesByType('resource').map(function (r) { return r.name; });
    var out = document.createElement('pre');
    out.id = 'drowsy-probe';
    out.textContent = JSON.stringify({images: images, resources: resources, errors: errors, title: document.title});
    document.body.appendChild(out);
  });
})();
</script>"""


def probe(html: Path, workdir: Path) -> dict:
    """Load ``html`` (a copy with the probe, beside the original so relative links resolve)."""
    text = html.read_text()
    copy = html.with_name(f".probe-{html.name}")
    head = re.search(r"<head[^>]*>", text)
    copy.write_text(text[: head.end()] + PROBE + text[head.end():] if head else PROBE + text)
    try:
        res = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={workdir / 'profile'}", "--virtual-time-budget=10000",
                              "--dump-dom", copy.resolve().as_uri()], capture_output=True, text=True, timeout=120)
    finally:
        copy.unlink()
    m = re.search(r'<pre id="drowsy-probe">(.*?)</pre>', res.stdout, re.S)
    assert m, f"the probe did not report (rc {res.returncode}): {res.stderr[-1500:]}"
    import html as _html

    return json.loads(_html.unescape(m.group(1)))


def screenshot(html: Path, png: Path, workdir: Path, width: int = 1200, height: int = 2200) -> None:
    subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={workdir / 'profile-shot'}", f"--window-size={width},{height}",
                    "--virtual-time-budget=10000", f"--screenshot={png.resolve()}", html.resolve().as_uri()],
                   capture_output=True, text=True, timeout=120, check=True)
