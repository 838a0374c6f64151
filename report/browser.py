"""The report in a real browser: Debian's headless Chromium through chromedriver (selenium).

``python -m report.browser REPORT.html SHOT.png`` saves what a reader sees in
the first 1400 x 1000 pixels and prints where the findings summary and Figure 2
are; the browser test (tests/test_report_browser.py) reads the same
:func:`page_state`: every image and video loaded, the page's width against the
window's, the rectangles of the summary table and of Figure 2, and the
console's errors.

Chromium runs headless with no sandbox (root), no GPU, and none of its
background connections (this machine's network is closed: they would show up
as console errors), in a fresh empty profile.
"""

from __future__ import annotations

import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--mute-audio", "--hide-scrollbars")
#: seconds a page has to load its images and videos
LOAD_TIMEOUT = 30.0
#: narrower than this is emulated as a phone (mobile viewport)
PHONE_WIDTH = 600

#: waits until every <img> is decoded and every <video> has its first frame (or failed),
#: then measures the page
PAGE_STATE_JS = """
const done = arguments[arguments.length - 1];
const timeout = arguments[0];
function rect(el) {
  if (!el) return null;
  const r = el.getBoundingClientRect();
  return {top: r.top + window.scrollY, bottom: r.bottom + window.scrollY,
          left: r.left, right: r.right, width: r.width, height: r.height};
}
function image(img) {
  return img.decode().catch(() => null);
}
function video(v) {
  if (v.readyState >= 2 || v.error) return Promise.resolve();
  return new Promise(ok => {
    v.addEventListener('loadeddata', ok, {once: true});
    v.addEventListener('error', ok, {once: true});
  });
}
const imgs = Array.from(document.images), vids = Array.from(document.querySelectorAll('video'));
const loaded = Promise.all([...imgs.map(image), ...vids.map(video)]);
const late = new Promise(ok => setTimeout(ok, timeout * 1000));
Promise.race([loaded, late]).then(() => {
  const fig2 = imgs.find(i => (i.alt || '').startsWith('Figure 2'));
  done({
    images: imgs.map(i => ({alt: i.alt, naturalWidth: i.naturalWidth,
                            naturalHeight: i.naturalHeight, rect: rect(i)})),
    videos: vids.map(v => ({src: v.getAttribute('src'), readyState: v.readyState,
                            videoWidth: v.videoWidth, videoHeight: v.videoHeight,
                            error: v.error ? v.error.code : null})),
    scrollWidth: document.documentElement.scrollWidth,
    innerWidth: window.innerWidth, innerHeight: window.innerHeight,
    summary: rect(document.getElementById('findings-summary')),
    figure2: rect(fig2),
  });
});
"""


class BrowserError(RuntimeError):
    """Chromium or chromedriver missing or failing (one-line message)."""


def _missing() -> list[str]:
    return [p for p in (CHROMIUM, CHROMEDRIVER) if not Path(p).is_file()]


@contextmanager
def headless_chromium(width: int = 1400, height: int = 1000):
    """A selenium driver of headless Chromium whose viewport is ``width`` x ``height``.

    Raises
    ------
    BrowserError
        Chromium or chromedriver is not installed, or does not start.
    """
    missing = _missing()
    if missing:
        raise BrowserError(f"{' and '.join(missing)} not found: install the Debian packages "
                           "chromium and chromium-driver (make test does, or apt-get install chromium chromium-driver)")
    from selenium import webdriver  # noqa: PLC0415 (only for the browser)
    from selenium.common.exceptions import WebDriverException  # noqa: PLC0415
    from selenium.webdriver.chrome.service import Service  # noqa: PLC0415

    profile = tempfile.mkdtemp(prefix="report-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    try:
        driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    except WebDriverException as exc:
        shutil.rmtree(profile, ignore_errors=True)
        raise BrowserError(f"chromium did not start: {exc.msg or exc}".splitlines()[0]) from exc
    try:
        driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
            "width": width, "height": height, "deviceScaleFactor": 1,
            "mobile": width < PHONE_WIDTH})
        driver.set_script_timeout(LOAD_TIMEOUT + 10)
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def page_state(driver, page: Path) -> dict:
    """Open ``page`` (a file) and measure it once its images and videos have loaded.

    Returns
    -------
    dict
        ``images`` (alt, naturalWidth, naturalHeight, rect), ``videos`` (src,
        readyState, videoWidth, videoHeight, error), ``scrollWidth``,
        ``innerWidth``, ``innerHeight``, ``summary`` and ``figure2`` (the
        rectangles, in page coordinates, of the findings summary table and of
        Figure 2's image, or None), and ``console_errors`` (the messages of
        level SEVERE).
    """
    driver.get(Path(page).resolve().as_uri())
    state = driver.execute_async_script(PAGE_STATE_JS, LOAD_TIMEOUT)
    state["console_errors"] = [e["message"] for e in driver.get_log("browser")
                               if e.get("level") == "SEVERE"]
    return state


def screenshot(page: Path, png: Path, width: int = 1400, height: int = 1000) -> dict:
    """Save the first ``width`` x ``height`` pixels of ``page`` to ``png``.

    Returns
    -------
    dict
        The page's :func:`page_state`.

    Raises
    ------
    BrowserError
        ``page`` is not a file, Chromium is missing or fails, ``png`` cannot be written.
    """
    page, png = Path(page), Path(png)
    if not page.is_file():
        raise BrowserError(f"REPORT '{page}' is not a file (give OUT/report.html)")
    from selenium.common.exceptions import WebDriverException  # noqa: PLC0415

    with headless_chromium(width, height) as driver:
        try:
            state = page_state(driver, page)
        except WebDriverException as exc:
            raise BrowserError(f"chromium could not measure '{page}': "
                               f"{exc.msg or exc}".splitlines()[0]) from exc
        if not driver.save_screenshot(str(png)):
            raise BrowserError(f"could not write the screenshot to '{png}'")
    return state


def describe(state: dict) -> str:
    """One line: where the summary and Figure 2 are, what loaded, the console's errors."""
    def edge(r, key):
        return f"{r[key]:.0f} px" if r else "missing"

    images = sum(i["naturalWidth"] > 0 for i in state["images"])
    videos = sum(v["videoWidth"] > 0 for v in state["videos"])
    return (f"viewport {state['innerWidth']} x {state['innerHeight']}, page width "
            f"{state['scrollWidth']}; findings summary bottom {edge(state['summary'], 'bottom')}, "
            f"Figure 2 top {edge(state['figure2'], 'top')} and bottom "
            f"{edge(state['figure2'], 'bottom')}; {images} of {len(state['images'])} images "
            f"and {videos} of {len(state['videos'])} videos loaded; "
            f"{len(state['console_errors'])} console errors")


def main(argv=None) -> int:
    """``python -m report.browser REPORT PNG [--width W] [--height H]``: the first screen."""
    import sys  # noqa: PLC0415

    from workflow.cli_base import OneLineParser, at_least  # noqa: PLC0415

    s = OneLineParser(prog="python -m report.browser", lead="report.browser: ",
                      description="The first screen of a report.html, by headless chromium, "
                                  "as PNG.")
    s.add_argument("page", metavar="REPORT", help="OUT/report.html")
    s.add_argument("png", metavar="PNG", help="the screenshot to write")
    s.add_argument("--width", type=at_least(200, "need at least 200"), default=1400,
                   help="window width in pixels (default 1400)")
    s.add_argument("--height", type=at_least(200, "need at least 200"), default=1000,
                   help="window height in pixels (default 1000)")
    args = s.parse_args(argv)
    try:
        state = screenshot(args.page, args.png, args.width, args.height)
    except BrowserError as exc:
        print(f"report.browser: {exc}", file=sys.stderr)
        return 2
    print(f"screenshot: {args.png}: {describe(state)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
