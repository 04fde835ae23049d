"""`tscl report --html DIR`: one self-contained page per experiment or table, from a SYNTHETIC
store (made-up rows through the real store API, in a temporary folder), read back as HTML and,
where Debian's chromium and chromium-driver and the `browser` extra (selenium) are installed,
opened in a real headless Chromium: no console error, every image shows, the page is not blank."""

import base64
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from helpers import write_curve_job

from tscl.experiments.parser import Document, expand

# each page is a `tscl report` of its own (its figures, bootstraps and start-up: 5-10 s)
pytestmark = [pytest.mark.xdist_group("report-page"), pytest.mark.slow]

GRID = """
[scale.syn]
teacher_steps = 3
student_steps = 10240  # whole rollouts: no rounding warning
[experiment.mine]
teacher = ["uniform", "lp", "thompson"]
seed = [1, 2]
[experiment.alone]
teacher = "none"
task = ["Empty-16x16", "FourRooms"]
seed = [1]
"""
CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Every job done but `lp` seed 2, which stays pending (the page lists it as such)."""
    root = tmp_path_factory.mktemp("synthetic-page-store")
    grid = root / "grid.toml"
    grid.write_text(GRID)
    jobs = expand(Document.load(grid), "syn")
    results = root / "results"
    for n, job in enumerate(jobs):
        if job.spec.teacher == "lp" and job.spec.seed == 2:
            continue
        write_curve_job(results, job, 3, lambda step, n=n: 0.02 * (n + 1) * (step + 1),
                        lambda step, n=n: np.roll(np.linspace(1, 3, 18), n + step) / 36,
                        student_steps=10240)  # fmt: skip
    return grid, results, jobs


class _Page(HTMLParser):
    """What a page holds: its images' sources, its links and scripts, its tables' cells."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.scripts, self.cells = [], [], [], []
        self.headings, self.subheadings = [], []  # h2: the page's sections; h3: within them
        self._cell = self._heading = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        if tag in ("a", "link") and "href" in attrs:
            self.links.append(attrs["href"])
        if tag == "script":
            self.scripts.append(attrs)
        if tag in ("td", "th"):
            self._cell = ""
        if tag in ("h2", "h3"):
            self._heading = ""
            self._level = tag

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data
        if self._heading is not None:
            self._heading += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.cells.append(self._cell.strip())
            self._cell = None
        if tag in ("h2", "h3") and self._heading is not None:
            (self.headings if self._level == "h2" else self.subheadings).append(
                self._heading.strip()
            )
            self._heading = None


def _tscl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tscl", *args], capture_output=True, text=True)


def _page(store, out: Path, *selection: str) -> tuple[str, _Page]:
    grid, results, _ = store
    done = _tscl("report", *selection, "--experiments", str(grid), "--results", str(results),
                 "--html", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"wrote {out / 'index.html'}" in done.stderr
    text = (out / "index.html").read_text()
    page = _Page()
    page.feed(text)
    return text, page


def test_an_experiments_page_holds_its_table_curves_maps_statistics_and_jobs(store, tmp_path):
    _, _, jobs = store
    text, page = _page(store, tmp_path / "page", "--experiment", "mine")
    assert page.headings == ["Table", "Learning curves", "Teacher sampling", "Statistics", "Jobs"]
    assert any(
        h.startswith("Probability of improvement: Experiment mine") for h in page.subheadings
    )
    assert any(h.startswith("Seeds needed to tell columns apart") for h in page.subheadings)
    mine = [j for j in jobs if "mine" in j.experiments]
    for job in mine:  # the job list: every job of the experiment, the pending one as pending
        row = page.cells.index(job.job_id)
        pending = job.spec.teacher == "lp" and job.spec.seed == 2
        assert page.cells[row + 1] == ("pending" if pending else "done")
    assert "5 of 6 done." in text
    assert {"uniform", "lp", "thompson"} <= set(page.cells)  # the table's columns
    # self-contained: every image embedded, no script, nothing linked outside
    assert len(page.images) == 3  # total curves, per-task curves, the sampling maps
    for source in page.images:
        assert source.startswith("data:image/png;base64,")
        assert base64.b64decode(source.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert page.scripts == [] and page.links == []
    assert not re.search(r"(src|href)=\"(https?:|//|file:)", text)
    assert "stratified-bootstrap" in text and "power 80%" in text  # what they mean


def test_a_tables_page_and_the_options_it_refuses(store, tmp_path):
    grid, results, _ = store
    _, page = _page(store, tmp_path / "table", "--table", "gridworld-best")
    assert page.headings[0] == "Table" and "None" in page.cells  # the None column
    refused = _tscl("report", "--experiment", "mine", "--figure", "learning-curves",
                    "--experiments", str(grid), "--results", str(results), "--html", str(tmp_path / "x"))  # fmt: skip
    assert (
        refused.returncode == 2
        and "--html DIR takes --experiment NAME or --table NAME" in refused.stderr
    )
    assert not (tmp_path / "x").exists()


def _browser():
    if not (CHROMIUM.exists() and CHROMEDRIVER.exists()):
        pytest.skip("no browser: install Debian's chromium and chromium-driver to open the page")
    webdriver = pytest.importorskip(
        "selenium.webdriver", reason="no selenium: pip install -e .[browser]"
    )
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--window-size=1400,1200"):  # fmt: skip
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = webdriver.ChromeService(executable_path=str(CHROMEDRIVER))
    return webdriver.Chrome(options=options, service=service)


def test_the_page_opens_in_headless_chromium_with_every_image_shown(store, tmp_path):
    _page(store, tmp_path / "page", "--experiment", "mine")
    driver = _browser()
    try:
        driver.get((tmp_path / "page" / "index.html").as_uri())
        errors = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        shown = driver.execute_script(
            "return Array.from(document.images).map(i => i.complete && i.naturalWidth > 0)"
        )
        height = driver.execute_script("return document.body.scrollHeight")
        shot = driver.get_screenshot_as_png()
    finally:
        driver.quit()
    assert errors == []
    assert shown == [True, True, True]
    assert height > 1200  # tables, three figures and the job list: longer than one screen
    import matplotlib.image

    pixels = matplotlib.image.imread(__import__("io").BytesIO(shot), format="png")
    assert pixels[..., :3].std() > 0.05  # not a blank page


def test_the_browser_check_sees_a_broken_image(tmp_path):
    """The browser test can fail: a page whose image does not decode shows it as not shown."""
    page = tmp_path / "broken.html"
    page.write_text(
        '<!DOCTYPE html><html><body><img src="data:image/png;base64,AAAA"></body></html>'
    )
    driver = _browser()
    try:
        driver.get(page.as_uri())
        shown = driver.execute_script(
            "return Array.from(document.images).map(i => i.complete && i.naturalWidth > 0)"
        )
    finally:
        driver.quit()
    assert shown == [False]
