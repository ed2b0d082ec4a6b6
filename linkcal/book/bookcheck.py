"""Check the built HTML book in headless Chromium, page by page.

``python -m linkcal.book.bookcheck _build/html`` serves the folder on 127.0.0.1 (a stdlib
``http.server`` in a thread, on a free port), opens every page of the book in one headless
Chromium (Debian's ``/usr/bin/chromium``, driven with Playwright) and checks that

1. the page loads with HTTP 200, with no console error, no uncaught page error, no failed
   request (``requestfailed`` or a response >= 400) and no request to a non-loopback host
   (such requests are blocked before they leave the browser, and recorded);
2. every ``<img>`` in the article has decoded with ``naturalWidth > 0`` and every
   ``<figure>`` holds an image;
3. math renders: MathJax has finished (``MathJax.startup.promise``), every ``.math`` element
   holds an ``mjx-container``, no ``\\(``, ``\\[`` or ``\\begin{`` is left in the article's
   text, and MathJax reported no error (``merror``) and no undefined control sequence;
4. every link into the book (relative URLs, Sphinx cross-references ``a.reference.internal``
   included) names an existing file, its ``#fragment`` an existing id of that page, and no
   unresolved Sphinx reference is left (an ``.xref`` outside a link, or ``??`` in the text).

It prints one line per page, ``ok`` or the problems, and exits 1 naming the failing pages
(2 for bad arguments). Never run ``playwright install``: the browser is the system's.
"""

from __future__ import annotations

import argparse
import functools
import html.parser
import http.server
import ipaddress
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urljoin, urlsplit

__all__ = ["CHROMIUM", "CHROMIUM_FLAGS", "Problem", "PageReport", "book_pages", "check_book", "main"]

CHROMIUM = "/usr/bin/chromium"

#: Without these Chromium talks to Google hosts on its own (there is no network here but the
#: package registries). Even with them it still looks up update.googleapis.com and
#: accounts.google.com, so the host resolver is told to resolve no name but localhost: no DNS
#: query leaves the browser. Playwright adds a fresh ``--user-data-dir`` of its own (launch()).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1",
)

PAGE_TIMEOUT = 30.0  # seconds, for everything done on one page
_MATHJAX_GRACE = 10.0  # seconds for MathJax to appear once the page has loaded
_IDLE_WAIT = 3.0  # seconds at most for late requests (fonts, async scripts) to settle
_LOCAL_HOSTS = {"localhost", "localhost.localdomain"}


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a page: ``kind`` is one of http, console, pageerror, request,
    external, image, figure, math, link, xref, timeout, browser."""

    kind: str
    detail: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.detail}"


@dataclass
class PageReport:
    page: str  # path relative to the book's folder, with forward slashes
    problems: list[Problem] = field(default_factory=list)
    seconds: float = 0.0
    #: what was checked: {"images": n, "math": n, "links": n}
    checked: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def kinds(self) -> set[str]:
        return {p.kind for p in self.problems}

    def add(self, kind: str, detail: str) -> None:
        problem = Problem(kind, detail)
        if problem not in self.problems:
            self.problems.append(problem)

    def line(self) -> str:
        if self.ok:
            done = ", ".join(f"{n} {what}" for what, n in self.checked.items())
            return f"{self.page}: ok ({done + ', ' if done else ''}{self.seconds:.1f} s)"
        return f"{self.page}: " + "; ".join(map(str, self.problems))


# --------------------------------------------------------------------------- the static side

class _PageFacts(html.parser.HTMLParser):
    """Ids (and ``<a name>``) of a page, and the target of a ``<meta http-equiv=refresh>``."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.refresh: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if tag == "a" and a.get("name"):
            self.ids.add(a["name"])
        if tag == "meta" and (a.get("http-equiv") or "").lower() == "refresh":
            content = a.get("content") or ""
            for part in content.split(";")[1:]:
                key, _, value = part.strip().partition("=")
                if key.strip().lower() == "url":
                    self.refresh = value.strip().strip("'\"")

    handle_startendtag = handle_starttag


@functools.lru_cache(maxsize=256)
def _facts(path: Path, mtime_ns: int) -> _PageFacts:  # mtime in the key: a rebuilt page is re-read
    parser = _PageFacts()
    parser.feed(path.read_text(encoding="utf-8", errors="replace"))
    parser.close()
    return parser


def _page_facts(path: Path) -> _PageFacts:
    return _facts(path, path.stat().st_mtime_ns)


def book_pages(html_dir: str | os.PathLike) -> list[str]:
    """The book's pages: every ``.html`` file under ``html_dir``, relative and sorted, leaving
    out folders whose name starts with ``_`` or ``.`` (``_static``, ``_sources``, caches)."""
    root = Path(html_dir)
    pages = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(("_", ".")))
        for name in filenames:
            if name.endswith(".html"):
                pages.append((Path(dirpath) / name).relative_to(root).as_posix())
    return sorted(pages)


def _is_external(url: str) -> bool:
    """True for a network URL whose host is not on the loopback interface."""
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https", "ws", "wss", "ftp"):
        return False  # data:, blob:, about:, chrome-error: ... never leave the machine
    host = (parts.hostname or "").lower()
    if host in _LOCAL_HOSTS:
        return False
    try:
        return not ipaddress.ip_address(host).is_loopback
    except ValueError:
        return True


# --------------------------------------------------------------------------- the local server

class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args) -> None:  # noqa: A002 - the stdlib's name
        pass


class _Server(http.server.ThreadingHTTPServer):
    daemon_threads = True

    def handle_error(self, request, client_address) -> None:
        pass  # the browser dropping a connection is not the book's problem


class _LocalSite:
    """``html_dir`` served on 127.0.0.1 on a free port, in a daemon thread."""

    def __init__(self, html_dir: Path) -> None:
        handler = functools.partial(_QuietHandler, directory=str(html_dir))
        self.server = _Server(("127.0.0.1", 0), handler)
        self.origin = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever, name="bookcheck-http",
                                       kwargs={"poll_interval": 0.1}, daemon=True)

    def __enter__(self) -> _LocalSite:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=5)


# --------------------------------------------------------------------------- in the page

_JS_IMAGES = r"""async () => {
  const root = document.querySelector('article') || document.body;
  const imgs = Array.from(root.querySelectorAll('img'));
  const bad = [];
  await Promise.all(imgs.map(async (img) => {
    if (img.loading === 'lazy') img.loading = 'eager';
    let decoded = true;
    try {
      await Promise.race([img.decode(), new Promise((_, no) => setTimeout(() => no('timeout'), 5000))]);
    } catch (e) { decoded = false; }
    const svg = /\.svg(\?|#|$)/i.test(img.currentSrc || img.src || '');
    if (!(decoded && img.complete && (img.naturalWidth > 0 || svg)))
      bad.push(img.getAttribute('src') || '(no src)');
  }));
  const media = 'img, svg, object, embed, canvas, video, iframe, picture';
  const empty = Array.from(root.querySelectorAll('figure')).filter(f => !f.querySelector(media))
    .map(f => f.id || (f.querySelector('figcaption') || f).textContent.replace(/\s+/g, ' ').trim().slice(0, 60));
  return {bad, empty, count: imgs.length};
}"""

_JS_MATHJAX_STATE = r"""() => {
  const script = Array.from(document.scripts).some(s => /mathjax/i.test(s.src || ''));
  const mj = window.MathJax;
  return {script, startup: !!(mj && mj.startup)};
}"""

_JS_MATHJAX_WAIT = r"""() => MathJax.startup.promise.then(() => 'done')"""

# Runs one of the page functions above (sync or async) and leaves its outcome in a global, so
# that every wait has a deadline: page.evaluate() has none and would hang on a stuck page.
_JS_RUN = r"""(src) => {
  window.__bookcheck = undefined;
  Promise.resolve().then(() => (0, eval)('(' + src + ')')()).then(
    (value) => { window.__bookcheck = {value: value === undefined ? null : value}; },
    (error) => { window.__bookcheck = {error: String((error && error.stack) || error)}; });
  return true;
}"""

_JS_MATH = r"""() => {
  const root = document.querySelector('article') || document.body;
  const snip = (s) => (s || '').replace(/\s+/g, ' ').trim().slice(0, 70);
  const unrendered = Array.from(root.querySelectorAll('.math')).filter(el => !el.querySelector('mjx-container'));
  const skip = 'pre, code, kbd, samp, script, style, textarea, mjx-container';
  const leftover = [], marks = [];
  const walker = document.createTreeWalker(root, NodeFilter.SHOW_TEXT);
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const p = n.parentElement;
    if (!p || p.closest(skip) || unrendered.some(el => el.contains(n))) continue;
    if (/\\\(|\\\[|\\begin\{/.test(n.nodeValue)) leftover.push(snip(n.nodeValue));
    if (/\?\?/.test(n.nodeValue)) marks.push(snip(n.nodeValue));
  }
  const errors = [];
  const mj = window.MathJax;
  if (mj && mj.startup && mj.startup.document && mj.startup.document.math) {
    for (const item of mj.startup.document.math) {
      let bad = null;
      if (item.root && item.root.walkTree) item.root.walkTree((node) => {
        if (bad) return;
        if (node.isKind('merror')) {
          const message = node.attributes.get('data-mjx-error');
          bad = 'MathJax error' + (message ? ' "' + message + '"' : '');
        } else if (node.isKind('mtext') && node.attributes.get('mathcolor') === 'red') {
          const text = node.childNodes.map(c => (c.getText ? c.getText() : '')).join('');
          if (text.startsWith('\\')) bad = 'undefined control sequence ' + text;
        }
      });
      if (bad) errors.push(bad + ' in ' + snip(item.math));
    }
  }
  const merror = document.querySelectorAll('mjx-merror').length;
  if (merror && !errors.length) errors.push(merror + ' mjx-merror element(s)');
  const count = root.querySelectorAll('.math').length;
  return {unrendered: unrendered.map(el => snip(el.textContent)), leftover, errors, marks, count};
}"""

_JS_LINKS = r"""() => {
  const links = Array.from(document.querySelectorAll('a[href]')).map(a => ({
    href: a.getAttribute('href'), abs: a.href, xref: a.classList.contains('internal'),
    text: (a.textContent || '').replace(/\s+/g, ' ').trim().slice(0, 50)}));
  const ids = Array.from(document.querySelectorAll('[id]')).map(e => e.id)
    .concat(Array.from(document.querySelectorAll('a[name]')).map(e => e.name));
  const root = document.querySelector('article') || document.body;
  const xrefs = Array.from(root.querySelectorAll('.xref')).filter(el => !el.closest('a'))
    .map(el => (el.textContent || '').replace(/\s+/g, ' ').trim().slice(0, 60));
  return {links, ids, xrefs};
}"""


def _short(url: str, origin: str) -> str:
    return url[len(origin):].lstrip("/") or "/" if url.startswith(origin) else url


class _Recorder:
    """Browser events of one page, turned into problems while ``active``."""

    def __init__(self, report: PageReport, origin: str) -> None:
        self.report = report
        self.origin = origin
        self.active = True
        self.blocked: set[str] = set()

    def console(self, msg) -> None:
        if not self.active or msg.type != "error":
            return
        text = msg.text
        if text.startswith("Failed to load resource"):
            return  # the same failure arrives as a requestfailed event or a response >= 400
        where = msg.location or {}
        if where.get("url"):
            text += f" ({_short(where['url'], self.origin)}:{where.get('lineNumber', 0) + 1})"
        self.report.add("console", text)

    def pageerror(self, error) -> None:
        if self.active:
            self.report.add("pageerror", str(getattr(error, "message", None) or error))

    def requestfailed(self, request) -> None:
        if not self.active or request.url in self.blocked:
            return
        failure = request.failure or "failed"
        self.report.add("request", f"{_short(request.url, self.origin)} ({failure})")

    def response(self, response) -> None:
        if self.active and response.status >= 400:
            self.report.add("request", f"{_short(response.url, self.origin)} (HTTP {response.status})")

    def route(self, route) -> None:
        url = route.request.url
        self.blocked.add(url)
        if self.active:
            self.report.add("external", f"request to a non-loopback host blocked: {url}")
        route.abort("blockedbyclient")


# --------------------------------------------------------------------------- the checks

def _check_links(report: PageReport, html_dir: Path, page: str, origin: str, found: dict) -> None:
    here = (html_dir / page).resolve()
    dom_ids = set(found["ids"])
    seen: set[tuple[str, str]] = set()
    report.checked["links"] = len(found["links"])
    for link in found["links"]:
        href = (link["href"] or "").strip()
        if not href or href.startswith(("javascript:", "mailto:", "tel:", "data:")):
            continue
        parts = urlsplit(link["abs"])
        if f"{parts.scheme}://{parts.netloc}" != origin:
            if link["xref"]:
                report.add("link", f"cross-reference {href!r} leaves the book")
            continue  # an external link: not followed, never loaded
        rel = unquote(parts.path).lstrip("/")
        fragment = unquote(parts.fragment)
        if (rel, fragment) in seen:
            continue
        seen.add((rel, fragment))
        target = (html_dir / rel).resolve()
        if rel == "" or rel.endswith("/") or target.is_dir():
            target = target / "index.html"
        what = "cross-reference" if link["xref"] else "link"
        label = f"{what} {href!r}" + (f" ({link['text']})" if link["text"] else "")
        if not target.is_relative_to(html_dir) or not target.is_file():
            report.add("link", f"{label}: no such file {rel or '/'}")
            continue
        if fragment and target.suffix == ".html":
            ids = _page_facts(target).ids
            if target == here:
                ids = ids | dom_ids
            if fragment not in ids:
                report.add("link", f"{label}: no id {fragment!r} in {target.relative_to(html_dir).as_posix()}")
    for text in found["xrefs"]:
        report.add("xref", f"unresolved reference {text!r}")


def _check_page(context, html_dir: Path, page: str, origin: str, timeout: float) -> PageReport:
    report = PageReport(page)
    start = time.monotonic()
    deadline = start + timeout

    def left(cap: float | None = None) -> float:  # milliseconds, for Playwright
        seconds = deadline - time.monotonic()
        if cap is not None:
            seconds = min(seconds, cap)
        return round(max(seconds, 0.05) * 1000)

    recorder = _Recorder(report, origin)
    browser_page = context.new_page()
    browser_page.on("console", recorder.console)
    browser_page.on("pageerror", recorder.pageerror)
    browser_page.on("requestfailed", recorder.requestfailed)
    browser_page.on("response", recorder.response)
    browser_page.route(_is_external, recorder.route)
    url = f"{origin}/{page}"
    refresh = _page_facts(html_dir / page).refresh
    if refresh is not None:
        # A redirect page (the book's top index.html): check that its target exists and that the
        # browser goes there, but answer with a blank page: the target is checked on its own.
        target = urljoin(url, refresh).split("#")[0]
        browser_page.route(lambda u: u.split("#")[0] == target,
                           lambda route: route.fulfill(status=200, content_type="text/html",
                                                       body="<!DOCTYPE html><title>redirected</title>"))
    try:
        response = browser_page.goto(url, wait_until="load", timeout=left())
        if response is None or response.status != 200:
            report.add("http", f"{page} answered HTTP {response.status if response else 'nothing'}")
            return report
        if refresh is not None:
            found = {"links": [{"href": refresh, "abs": urljoin(url, refresh), "xref": False, "text": "redirect"}],
                     "ids": [], "xrefs": []}
            _check_links(report, html_dir, page, origin, found)
            if report.ok:
                browser_page.wait_for_url(lambda u: u.split("#")[0] == target, timeout=left())
            return report
        _check_content(report, browser_page, html_dir, page, origin, left)
    except Exception as error:  # noqa: BLE001 - Playwright's TimeoutError and Error, and a closed page
        kind = "timeout" if type(error).__name__ == "TimeoutError" else "browser"
        report.add(kind, f"{str(error).splitlines()[0] if str(error) else type(error).__name__} "
                         f"(page budget {timeout:g} s)")
    finally:
        recorder.active = False
        report.seconds = time.monotonic() - start
        try:
            browser_page.close()
        except Exception:  # noqa: BLE001 - the browser went away; the report says why
            pass
    return report


def _run(browser_page, js: str, left: Callable[..., float]):
    """The JSON value of the page function ``js``, awaited, within the page's time budget."""
    browser_page.wait_for_function(_JS_RUN, arg=js, timeout=left(), polling=50)
    box = browser_page.wait_for_function("() => window.__bookcheck", timeout=left(), polling=50).json_value()
    if "error" in box:
        raise RuntimeError(f"in-page check failed: {box['error'].splitlines()[0]}")
    return box["value"]


def _check_content(report: PageReport, browser_page, html_dir: Path, page: str, origin: str,
                   left: Callable[..., float]) -> None:
    # 3. math first: MathJax typesets after the load event
    state = _run(browser_page, _JS_MATHJAX_STATE, left)
    if state["script"]:
        if not state["startup"]:
            report.add("math", "MathJax did not start (its script failed to load or run)")
        else:
            try:
                browser_page.wait_for_function("() => window.MathJax.startup.promise",
                                               timeout=left(_MATHJAX_GRACE), polling=50)
            except Exception as error:  # noqa: BLE001 - Playwright's TimeoutError
                if type(error).__name__ != "TimeoutError":
                    raise
                report.add("math", f"MathJax did not begin typesetting within {_MATHJAX_GRACE:g} s")
            else:
                try:
                    _run(browser_page, _JS_MATHJAX_WAIT, left)
                except RuntimeError as error:
                    report.add("math", f"MathJax failed: {error}")
    # late requests (web fonts MathJax asked for, async scripts) must also succeed
    try:
        browser_page.wait_for_load_state("networkidle", timeout=left(_IDLE_WAIT))
    except Exception as error:  # noqa: BLE001 - a page that keeps polling is not a failure here
        if type(error).__name__ != "TimeoutError":
            raise
    math = _run(browser_page, _JS_MATH, left)
    report.checked["math"] = math["count"]
    if math["unrendered"]:
        n = len(math["unrendered"])
        report.add("math", f"{n} unrendered math element(s), e.g. {math['unrendered'][0]!r}"
                           + ("" if state["script"] else " (the page loads no MathJax)"))
    for text in math["leftover"][:5]:
        report.add("math", f"TeX left in the text: {text!r}")
    if len(math["leftover"]) > 5:
        report.add("math", f"... and {len(math['leftover']) - 5} more text(s) with TeX left")
    for text in math["errors"]:
        report.add("math", text)
    for text in math["marks"][:5]:
        report.add("xref", f"'??' in the text (an unresolved reference?): {text!r}")
    # 2. figures
    images = _run(browser_page, _JS_IMAGES, left)
    report.checked["images"] = images["count"]
    for src in images["bad"]:
        report.add("image", f"<img src={src!r}> did not render (naturalWidth 0)")
    for name in images["empty"]:
        report.add("figure", f"figure {name!r} holds no image")
    # 4. links and cross-references
    _check_links(report, html_dir, page, origin, _run(browser_page, _JS_LINKS, left))


def check_book(html_dir: str | os.PathLike, chromium: str = CHROMIUM, *,
               pages: Sequence[str] | None = None, timeout: float = PAGE_TIMEOUT,
               progress: Callable[[PageReport], None] | None = None) -> list[PageReport]:
    """Open every page of the HTML book in ``html_dir`` (or only ``pages``, paths relative to
    it) in one headless ``chromium``, in sequence, and report on each: see the module's doc.
    ``timeout`` is the budget in seconds for one page; ``progress`` is called with each report
    as soon as its page is done."""
    from playwright.sync_api import sync_playwright

    root = Path(html_dir).resolve()
    if not root.is_dir():
        raise FileNotFoundError(f"no such folder: {html_dir}")
    todo = list(pages) if pages is not None else book_pages(root)
    reports: list[PageReport] = []
    with _LocalSite(root) as site, sync_playwright() as pw:
        # Playwright gives the browser a fresh --user-data-dir of its own and removes it after.
        browser = pw.chromium.launch(executable_path=chromium, headless=True, args=list(CHROMIUM_FLAGS))
        try:
            for page in todo:
                # a new context for each page: every page is a reader's first visit, whatever the order
                context = browser.new_context(service_workers="block", viewport={"width": 1280, "height": 900})
                try:
                    report = _check_page(context, root, page, site.origin, timeout)
                finally:
                    context.close()
                reports.append(report)
                if progress is not None:
                    progress(report)
        finally:
            browser.close()
    return reports


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m linkcal.book.bookcheck",
        description="Check the built HTML book in headless Chromium: loads, figures, math, links.")
    parser.add_argument("html_dir", help="the built book, e.g. _build/html")
    parser.add_argument("--chromium", default=CHROMIUM, help=f"the browser to drive (default {CHROMIUM})")
    parser.add_argument("--timeout", type=float, default=PAGE_TIMEOUT,
                        help=f"seconds allowed for one page (default {PAGE_TIMEOUT:g})")
    parser.add_argument("pages", nargs="*", help="only these pages (paths relative to html_dir)")
    args = parser.parse_args(argv)

    root = Path(args.html_dir)
    if not root.is_dir():
        parser.error(f"no such folder: {args.html_dir} (build the book first: make book)")
    pages = args.pages or book_pages(root)
    if not pages:
        parser.error(f"no .html page under {args.html_dir}")
    missing = [p for p in pages if not (root / p).is_file()]
    if missing:
        parser.error(f"no such page: {', '.join(missing)}")
    if not (os.path.isfile(args.chromium) and os.access(args.chromium, os.X_OK)):
        parser.error(f"no browser at {args.chromium} (apt-get install -y chromium)")
    if args.timeout <= 0:
        parser.error("--timeout must be positive")

    start = time.monotonic()
    try:
        reports = check_book(root, args.chromium, pages=pages, timeout=args.timeout,
                             progress=lambda r: print(r.line(), flush=True))
    except Exception as error:  # noqa: BLE001 - the browser could not be started or driven
        print(f"bookcheck: cannot run Chromium: {error}", file=sys.stderr)
        return 1
    failing = [r.page for r in reports if not r.ok]
    seconds = time.monotonic() - start
    if failing:
        print(f"bookcheck: {len(failing)} of {len(reports)} pages failed ({seconds:.1f} s): "
              + ", ".join(failing))
        return 1
    print(f"bookcheck: all {len(reports)} pages ok ({seconds:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
