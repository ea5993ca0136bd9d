"""Headless Chromium driven by Selenium for the live scope's tests, and helpers that read the
page as the browser holds it (its Bokeh document, the text it renders inside shadow roots)."""

from __future__ import annotations

import shutil
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--window-size=1400,1000")
"""Chromium's flags on this closed network (without the background-networking ones its
connections are refused)."""


def need_chromium() -> None:
    """Skip, saying why, when Debian's chromium or chromium-driver is missing (``.ci/run``
    installs both)."""
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    if missing:
        pytest.skip(f"no headless browser: {', '.join(missing)} missing "
                    "(apt-get install chromium chromium-driver; .ci/run does)")


@contextmanager
def chromium(profile: Path) -> Iterator[Any]:
    """A headless Chromium with a fresh profile in ``profile``, quit on the way out."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    need_chromium()
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile}")
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    try:
        driver.set_page_load_timeout(20)
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


T = TypeVar("T")


def poll(read: Callable[[], T], timeout_s: float, every_s: float = 0.05) -> T:
    """``read()`` until it returns something true, or the last value after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    value = read()
    while not value and time.monotonic() < deadline:
        time.sleep(every_s)   # polling the browser, with a deadline
        value = read()
    return value


DOC = "const doc = window.Bokeh && Bokeh.documents && Bokeh.documents[0];"

LATEST_T = DOC + """
if (!doc) return null;
const src = doc.get_model_by_name('ticks');
if (!src) return null;
const data = src.data;
const t = data instanceof Map ? data.get('t') : data['t'];
return t && t.length ? Number(t[t.length - 1]) : null;
"""
"""The latest tick time [s] the browser's copy of the streamed rows holds."""

HAS_MODEL = DOC + "return !!(doc && doc.get_model_by_name(arguments[0]));"

CHART = DOC + """
const fig = doc && doc.get_model_by_name(arguments[0]);
if (!fig) return null;
const legend = fig.center.find(m => m.items !== undefined);
return {lines: fig.renderers.map(r => r.name),
        legend: legend ? legend.items.map(i => i.label.value) : [],
        yaxis: fig.left.map(a => a.axis_label)};
"""
"""A chart's lines (``line:COLUMN``), legend labels and y axis labels, as the browser has
them."""

MODEL_TEXT = DOC + """
const model = doc && doc.get_model_by_name(arguments[0]);
return model ? model.text : '';
"""
"""The text of a Div as the browser's document holds it (what it renders)."""

VIEW = DOC + """
const model = doc && doc.get_model_by_name(arguments[0]);
const view = model && Bokeh.index.find_one(model);
const root = view && view.shadow_el;
"""

SWATCHES = DOC + """
const fig = doc && doc.get_model_by_name(arguments[0]);
const legend = fig && fig.center.find(m => m.items !== undefined);
const view = legend && Bokeh.index.find_one(legend);
const root = view && view.shadow_el;
if (!root) return null;
return Array.from(root.querySelectorAll('canvas')).map(c => {
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let rgb = null, most = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (d[i + 3] > most) { most = d[i + 3]; rgb = [d[i], d[i + 1], d[i + 2]]; }
  }
  return rgb;
});
"""
"""The colour [r, g, b] of the most opaque pixel of each swatch a chart's legend painted (null
for a swatch with nothing painted), in the legend's order."""

CHOOSER_INPUT = VIEW + "return root ? root.querySelector('input.choices__input--cloned') : null;"
"""A chooser's (MultiChoice's) search box, in its view's shadow root (a Selenium element)."""

CHOOSER_ITEM = VIEW + """
if (!root) return null;
const items = root.querySelectorAll('.choices__list--dropdown .choices__item--choice');
return Array.from(items).find(i => i.dataset.value === arguments[1]) || null;
"""
"""The item of a chooser's open list whose value is the argument (a Selenium element)."""


def choose(driver: Any, chooser: str, value: str, timeout_s: float = 10.0) -> bool:
    """Add ``value`` to the chooser named ``chooser`` as a person does: click its search box
    (the list opens), click the value's item in the list, press Escape (the list closes).
    False if the box or the item is not there within ``timeout_s``."""
    box = poll(lambda: driver.execute_script(CHOOSER_INPUT, chooser), timeout_s)
    if not box:
        return False
    box.click()
    item = poll(lambda: driver.execute_script(CHOOSER_ITEM, chooser, value), timeout_s)
    if not item:
        return False
    from selenium.webdriver.common.keys import Keys

    item.click()
    box.send_keys(Keys.ESCAPE)   # the list closes, as a person leaves it
    return True


DEEP = """
function walk(root, out) {
  out.push(root);
  root.querySelectorAll('*').forEach(e => { if (e.shadowRoot) walk(e.shadowRoot, out); });
  return out;
}
const roots = walk(document, []);
"""

TEXT = DEEP + "return roots.map(r => (r.body || r).textContent || '').join(' ');"
"""Every text the page renders, inside Bokeh's shadow roots too."""

BUTTONS = DEEP + """
return roots.flatMap(r => Array.from(r.querySelectorAll('button')))
            .filter(b => b.textContent.includes(arguments[0]));
"""
"""The rendered buttons whose text holds the argument (Selenium elements, to click)."""


def open_page(driver: Any, url: str, model: str = "ticks", timeout_s: float = 20.0) -> bool:
    """Load ``url`` and wait until its Bokeh document holds ``model``."""
    driver.get(url)
    return bool(poll(lambda: driver.execute_script(HAS_MODEL, model), timeout_s))


def post(url: str) -> int:
    """POST an empty body to ``url``; the reply's status code (403 included)."""
    try:
        with urllib.request.urlopen(urllib.request.Request(url, data=b"", method="POST"),
                                    timeout=5) as reply:
            return int(reply.status)
    except urllib.error.HTTPError as err:
        return err.code


SOURCE_LENGTHS = DOC + """
const out = {};
if (!doc) return out;
for (const model of doc._all_models.values()) {
  if (model.type === 'ColumnDataSource' && model.name) {
    const data = model.data;
    const keys = data instanceof Map ? Array.from(data.keys()) : Object.keys(data);
    const first = keys.length ? (data instanceof Map ? data.get(keys[0]) : data[keys[0]]) : [];
    out[model.name] = first.length;
  }
}
return out;
"""
"""Each named data source of the browser's document and its number of rows."""

NETWORK = """
return performance.getEntriesByType('resource').map(e => e.name)
  .filter(n => n.startsWith('http:') || n.startsWith('https:'));
"""
"""Every resource the page fetched over the network."""
