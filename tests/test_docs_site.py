"""The documentation site (``make docs``) as a reader meets it: built with warnings as errors, opened
in a real browser (Debian's chromium, headless, driven by Playwright), every env page without
console errors and with its animation and plot displayed, every internal link resolving; and the
tutorials' code blocks run as they stand.

The browser checks are marked slow (they build the site, ~1.5 min cold, and need chromium):
``.ci/run`` runs ``make docs`` and then this file.  Screenshots of every page land in
``docs/_build/screenshots/``.
"""

from __future__ import annotations

import functools
import http.server
import re
import shutil
import subprocess
import sys
import threading
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urljoin, urlsplit

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
HTML = DOCS / "_build" / "html"
SCREENSHOTS = DOCS / "_build" / "screenshots"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
TUTORIALS = ("first-env.md", "training.md", "own-system.md")
# own-system.md derives and compiles users' systems (~25 s cold): .ci/run's browser step runs this
# whole file, make test the other two
SLOW_TUTORIALS = ("own-system.md",)


def env_pages() -> list[str]:
    from mech_envs.registration import ENV_IDS

    return [f"envs/{env_id.split('/', 1)[1]}.html" for env_id in ENV_IDS]


@pytest.fixture(scope="module")
def site() -> Path:
    """The site as ``make docs`` builds it (incremental: fast when it is up to date)."""
    pytest.importorskip("sphinx", reason="the docs extra: make docs installs it")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            "docs",
            str(HTML),
        ],
        cwd=ROOT,
        check=True,
    )
    return HTML


@pytest.fixture(scope="module")
def server(site):
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    handler = functools.partial(Quiet, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()


@pytest.fixture(scope="module")
def browser():
    playwright = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: apt-get install -y chromium (.ci/run does)")
    with playwright.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_FLAGS)
        yield chromium
        chromium.close()


def open_page(browser, url: str):
    """The page at ``url`` once loaded, with the console errors, uncaught exceptions, failed and
    off-site requests it raised."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    origin = url[: url.index("/", len("http://")) + 1]
    page.on(  # the site works offline: nothing loads from elsewhere
        "request",
        lambda r: (
            None if r.url.startswith((origin, "data:")) else errors.append(f"off-site: {r.url}")
        ),
    )
    response = page.goto(url, wait_until="load")
    assert response is not None and response.status == 200, url
    page.wait_for_load_state("networkidle")
    return page, errors


IMAGES = """() => Array.from(document.querySelectorAll('article img')).map(i => ({
    src: i.getAttribute('src'), complete: i.complete, width: i.naturalWidth, height: i.naturalHeight,
    shown: i.getBoundingClientRect().width}))"""


@pytest.mark.slow
@pytest.mark.parametrize("page_path", env_pages())
def test_env_page_shows_its_animation_and_plot(browser, server, page_path):
    page, errors = open_page(browser, server + page_path)
    images = page.evaluate(IMAGES)
    animations = [i for i in images if i["src"].endswith(".webp")]
    plots = [i for i in images if i["src"].endswith("-plot.png")]
    assert animations and len(plots) == 1, images
    for image in animations + plots:
        assert image["complete"] and image["width"] > 0 and image["height"] > 0, image
        assert image["shown"] > 100, image  # laid out at a readable size
    headings = page.locator("article h2").all_inner_texts()
    for section in ("Description", "Action Space", "Observation Space", "Rewards", "Arguments"):
        assert any(h.startswith(section) for h in headings), (section, headings)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SCREENSHOTS / (Path(page_path).stem + ".png")), full_page=True)
    page.close()
    assert not errors, errors


@pytest.mark.slow
@pytest.mark.parametrize(
    "page_path",
    [
        "index.html",
        "envs/index.html",
        "physics.html",
        "results.html",
        "benchmarks.html",
        "api.html",
        "internals.html",
        *(f"tutorials/{Path(t).stem}.html" for t in TUTORIALS),
    ],
)
def test_pages_load_without_console_errors(browser, server, page_path):
    page, errors = open_page(browser, server + page_path)
    for image in page.evaluate(IMAGES):
        assert image["complete"] and image["width"] > 0, image
    if page_path == "index.html":  # the gallery: every env's animation, each a link to its page
        gallery = page.locator("article a img")
        assert gallery.count() == len(env_pages())
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    name = page_path.replace("/", "-").removesuffix(".html")
    page.screenshot(
        path=str(SCREENSHOTS / f"{name}.png"),
        full_page=page_path not in ("api.html", "internals.html"),
    )
    page.close()
    assert not errors, errors


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        for name in ("href", "src"):
            if attrs.get(name) and not (tag == "link" and attrs.get("rel") == "preconnect"):
                self.links.append(attrs[name])


@functools.cache
def _parsed(path: Path) -> _Links:
    parser = _Links()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


@pytest.mark.slow
def test_every_internal_link_resolves(site):
    """Every href and src of every page that stays on the site names a file of the build, and its
    #fragment an id in that file."""
    pages = sorted(site.rglob("*.html"))
    assert len(pages) > 15
    broken, checked = [], 0
    for page in pages:
        base = "file://" + str(page)
        for link in _parsed(page).links:
            if re.match(r"^(https?:|mailto:|data:|javascript:)", link):
                continue
            target = urlsplit(urljoin(base, link))
            path = Path(unquote(target.path))
            if path.is_dir():
                path = path / "index.html"
            checked += 1
            if not path.exists():
                broken.append(f"{page.relative_to(site)}: {link}")
            elif target.fragment and path.suffix == ".html":
                if unquote(target.fragment) not in _parsed(path).ids:
                    broken.append(f"{page.relative_to(site)}: {link} (no such anchor)")
    assert checked > 500 and not broken, broken[:20]


# ----- the tutorials' code --------------------------------------------------------------------
def python_blocks(markdown: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", markdown, flags=re.S | re.M)


@pytest.mark.parametrize(
    "tutorial",
    [pytest.param(t, marks=pytest.mark.slow) if t in SLOW_TUTORIALS else t for t in TUTORIALS],
)
def test_tutorial_code_runs(tutorial, tmp_path, monkeypatch):
    """Each tutorial's ```python blocks, in order and in one namespace, run without error."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    blocks = python_blocks((DOCS / "tutorials" / tutorial).read_text(encoding="utf-8"))
    assert blocks
    if tutorial == "first-env.md" and not shutil.which("ffmpeg"):
        pytest.importorskip("imageio_ffmpeg")  # RecordVideo's encoder (moviepy brings it)
    namespace: dict = {"__name__": "__tutorial__"}
    torch = pytest.importorskip("torch") if tutorial == "training.md" else None
    threads = torch.get_num_threads() if torch else None
    if torch:  # one thread: on a loaded 2-core machine torch's two fight (60 s instead of 3)
        torch.set_num_threads(1)
    try:
        for block in blocks:
            exec(compile(block, f"docs/tutorials/{tutorial}", "exec"), namespace)
    finally:
        if torch:
            torch.set_num_threads(threads)


def test_env_pages_tables_keep_their_columns():
    """Each env docstring's tables, as the site renders them (``docs/generate.py``), keep the
    header's number of cells in every row: a ``|`` inside a cell (``|action|``) is escaped."""
    import importlib
    import inspect

    sys.path.insert(0, str(DOCS))
    try:
        import generate
    finally:
        sys.path.remove(str(DOCS))
    import gymnasium as gym

    for env_id in generate.FIGURES_OF:
        module, _, name = gym.spec(env_id).entry_point.partition(":")
        doc = inspect.getdoc(getattr(importlib.import_module(module), name))
        header = None
        rows = 0
        for line in generate.docstring_to_myst(doc).splitlines():
            if not line.startswith("|"):
                header = None
                continue
            cells = len(re.split(r"(?<!\\)\|", line.strip())) - 2
            header = cells if header is None else header
            assert cells == header, (env_id, line)
            rows += 1
        assert rows > 5, env_id


def test_the_api_reference_is_user_first_and_every_module_is_on_one_page():
    """docs/api.md opens with what a user calls (making envs, the vector and SB3 envs, the
    controllers, their own system), then the envs' modules; every other module of the package is
    on docs/internals.md; none is on both or neither."""
    sys.path.insert(0, str(DOCS))
    try:
        import generate
    finally:
        sys.path.remove(str(DOCS))

    def listed(page: str) -> list[str]:
        return re.findall(r"^\.\. automodule:: (\S+)$", page, flags=re.M)

    api, internals = listed(generate.api_page()), listed(generate.internals_page())
    assert sorted(api + internals) == sorted(generate.modules())
    assert api[:2] == ["mech_envs", "mech_envs.ladders"]
    for user_first in ("mech_envs.vector", "mech_envs.controllers", "mech_envs.lagrangian"):
        assert api.index(user_first) < api.index("mech_envs.envs.intermediate_axis")
    assert "mech_envs.envs.task" in internals and "mech_envs.systems.rigid_body_fast" in internals
