"""The HTML report in a real browser: headless Chromium loads a site built from real smoke runs.

Playwright cannot download its own browser offline, so the test drives the system Chromium
(Debian package ``chromium``), which ``.ci/run``, and ``make test`` when run as root, install
when it is missing.
"""

from __future__ import annotations

import functools
import http.server
import json
import shutil
import sys
import threading
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Error as PlaywrightError
from playwright.sync_api import sync_playwright

from cases import store
from cases.convergence import converge
from cases.declarative import load_case_file
from cases.harness import run_case
from cases.registry import get_case
from cases.stability import sweep_grids
from reports.build import FIGURE_SECTIONS, build_site
from reports.figures import common
from reports.figures import history as history_figure

DATA = Path(__file__).parent / "data" / "toml_case"
# The fastest catalogue cases with a figure section (100 particles, 0.2 s: well under a second
# each once the solver is compiled); the first also gets a two-resolution convergence study and
# the second a two-point stability map (about a second together), so every kind of section
# that draws from a runs directory is on the page.
FIGURE_CASES = ("poiseuille", "couette")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
# Would run if the report pasted it raw: a script, and an image whose load error calls alert.
HOSTILE = "<script>alert(1)</script><img src=x onerror=alert(2)>"
# The summary table lists every p_relerr_mean_* metric, so a case file's metric of that name
# carries the case file's own text onto the page.
HOSTILE_METRIC = f"p_relerr_mean_P1 {HOSTILE}"

# Figures at the top level of the page: an <svg> inside another is part of that figure.
FIGURES_JS = """() => [...document.querySelectorAll('svg, img')]
    .filter(el => !el.parentElement.closest('svg'))
    .map(el => {
        const r = el.getBoundingClientRect();
        const h2 = document.evaluate('preceding::h2[1]', el, null,
            XPathResult.FIRST_ORDERED_NODE_TYPE, null).singleNodeValue;
        return {tag: el.tagName.toLowerCase(), width: r.width, height: r.height,
                section: h2 ? h2.textContent : null};
    })"""


# The text drawn in the history figure (its axis labels), as the browser renders it.
HISTORY_TEXT_JS = """() => {
    const h2 = [...document.querySelectorAll('h2')]
        .find(h => h.textContent === 'History across commits');
    let el = h2 && h2.nextElementSibling;
    while (el && el.tagName.toLowerCase() !== 'svg') el = el.nextElementSibling;
    return el ? [...el.querySelectorAll('text')].map(t => t.textContent).join(' ') : '';
}"""


@dataclass
class Site:
    index: Path
    cases: list[str]
    n_figures_emitted: int
    commits: tuple[str, ...] = ()


@dataclass
class LoadedPage:
    errors: list[str]
    dialogs: list[str]
    figures: list[dict[str, Any]]
    h2: list[str]
    body_text: str
    n_scripts: int
    n_onerror: int
    history_text: str = ""


def _hostile_case_file(tmp: Path) -> Path:
    """The test case file of tests/data with one more metric, named with markup."""
    case_file = tmp / "water_column.toml"
    # a JSON string of ASCII text is a valid TOML basic string
    case_file.write_text(
        (DATA / "water_column.toml").read_text()
        + '\n[[metrics]]\nseries = "P1"\nreference = "hydrostatic"\n'
        + f'kind = "relerr_mean"\nt_start = 0.5\nname = {json.dumps(HOSTILE_METRIC)}\n'
    )
    shutil.copy(DATA / "water_column_p1.csv", tmp)
    return case_file


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Site:
    tmp = tmp_path_factory.mktemp("report_browser")
    runs, history = tmp / "runs", tmp / "history.sqlite"
    cases = [get_case(name) for name in FIGURE_CASES]
    cases.append(load_case_file(_hostile_case_file(tmp)))
    for case in cases:
        result = run_case(
            case,
            case.resolve("smoke"),
            runs / case.name / "smoke" / "default",
            tier="smoke",
            progress=False,
        )
        # Recorded twice, as after two nightly runs, so the history section draws its figure.
        store.record_result(result, history)
        earlier = {**result, "started_utc": "2000-01-01T00:00:00+00:00", "git_commit": "0" * 40}
        store.record_result(earlier, history)
    converge(cases[0], [0.01, 0.005], tier="smoke", runs_dir=runs)
    sweep_grids(cases[1], {"c0": {"c0": ["2", "4"]}}, runs_dir=runs)

    # Count the figures as the builder makes them: every figure module draws through svg().
    emitted = 0
    draw = common.svg

    def counting_svg(fig: Any) -> str:
        nonlocal emitted
        emitted += 1
        return draw(fig)

    modules = [
        m
        for name, m in sys.modules.items()
        if name.startswith("reports.figures.") and getattr(m, "svg", None) is draw
    ]
    with pytest.MonkeyPatch.context() as mp:
        for module in modules:
            mp.setattr(module, "svg", counting_svg)
        index = build_site(runs, tmp / "site", history)
    commits = (history_figure.short("0" * 40), history_figure.short(result["git_commit"]))
    return Site(index, [c.name for c in cases], emitted, commits)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    # The request log would interleave with pytest's output; a failed request shows up as a
    # console error in the page instead.
    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture(scope="module")
def url(site: Site) -> Iterator[str]:
    """The site served over HTTP on localhost, as a reader would open it."""
    handler = functools.partial(_QuietHandler, directory=str(site.index.parent))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_port}/{site.index.name}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


@pytest.fixture(scope="module")
def chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        pytest.fail(
            "Chromium is not installed (no `chromium` on PATH); this test drives it headless. "
            "Install it with `apt-get install chromium` (as root; .ci/run does this itself, "
            "and so does `make test` when run as root)."
        )
    return path


@pytest.fixture(scope="module")
def page(chromium: str, url: str) -> LoadedPage:
    """The report loaded in headless Chromium, with what it logged and what it shows."""
    errors: list[str] = []
    dialogs: list[str] = []
    with sync_playwright() as pw:
        try:
            browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        except PlaywrightError as err:
            pytest.fail(f"{chromium} did not start headless: {err}")
        try:
            tab = browser.new_page()

            def on_console(message: Any) -> None:
                if message.type == "error":
                    errors.append(f"{message.text} at {message.location.get('url')}")

            tab.on("console", on_console)
            tab.on("pageerror", lambda e: errors.append(f"page error: {e}"))

            def on_dialog(dialog: Any) -> None:
                dialogs.append(dialog.message)
                dialog.dismiss()

            tab.on("dialog", on_dialog)
            response = tab.goto(url, wait_until="load")
            assert response is not None and response.ok, f"{url}: {response}"
            return LoadedPage(
                errors=errors,
                dialogs=dialogs,
                figures=tab.evaluate(FIGURES_JS),
                h2=tab.eval_on_selector_all("h2", "hs => hs.map(h => h.textContent)"),
                body_text=tab.inner_text("body"),
                n_scripts=tab.eval_on_selector_all("script", "els => els.length"),
                n_onerror=tab.eval_on_selector_all("[onerror]", "els => els.length"),
                history_text=tab.evaluate(HISTORY_TEXT_JS),
            )
        finally:
            browser.close()


def test_page_loads_without_console_or_page_errors(page: LoadedPage) -> None:
    assert page.errors == []


def test_every_figure_the_builder_drew_is_on_the_page_with_a_size(
    page: LoadedPage, site: Site
) -> None:
    assert len(page.figures) == site.n_figures_emitted
    for fig in page.figures:
        assert fig["width"] > 0 and fig["height"] > 0, fig


def test_each_section_is_there_with_its_figures(page: LoadedPage, site: Site) -> None:
    for name in ("Summary", *site.cases, "Convergence and cost", "History across commits"):
        assert name in page.h2
    per_section = Counter(fig["section"] for fig in page.figures)
    expected = {
        "Summary": 0,
        "poiseuille": 1,  # velocity profiles
        "couette": 2,  # velocity profiles and the stability map
        "toml-water-column": 0,  # no figure section: its runs are listed in a table
        "Convergence and cost": 1,
        "History across commits": 1,
    }
    assert {name: per_section[name] for name in expected} == expected
    assert {name for name in site.cases if expected[name]} == set(FIGURE_SECTIONS) & {*site.cases}


def test_text_from_a_case_file_is_shown_literally_and_never_runs(page: LoadedPage) -> None:
    assert HOSTILE_METRIC in page.body_text
    assert page.dialogs == []
    # the report itself has no script and no event handler attribute
    assert page.n_scripts == 0 and page.n_onerror == 0


def test_history_figure_shows_commits_on_its_axis(page: LoadedPage, site: Site) -> None:
    # the two records of each run: a made-up old commit in 2000 and this checkout's commit
    for label in (*site.commits, "2000-01-01"):
        assert label in page.history_text
    assert "commit (short hash, date of its first record)" in page.history_text
