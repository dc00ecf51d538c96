"""Check the internal links of the built site: every relative ``href``/``src`` names a file
of the build, and every ``#fragment`` an ``id`` on the page it points to.

    python docs/check_links.py docs/_build/html

Prints each broken link with the page it is on and exits 1 if there is any (0 otherwise).
External links (``http:``, ``https:``, ``mailto:``) are not followed: the build machine may
be offline, and they are not the site's own.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs) -> None:
        values = dict(attrs)
        for key in ("id", "name"):
            if values.get(key):
                self.ids.add(values[key])
        for key in ("href", "src"):
            if values.get(key) and not (
                tag == "link" and key == "href" and "canonical" in (values.get("rel") or "")
            ):
                self.links.append(values[key])


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8", errors="replace"))
    return page


def broken_links(site: Path) -> list[tuple[str, str, str]]:
    """``(page, link, why)`` of every broken internal link under ``site``."""
    site = site.resolve()
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    broken = []
    for path, page in pages.items():
        for link in page.links:
            parts = urlsplit(link)
            if parts.scheme or link.startswith("//") or link.startswith("javascript:"):
                continue
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append((str(path.relative_to(site)), link, "no such file"))
                continue
            fragment = unquote(parts.fragment)
            if fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if fragment not in ids:
                    broken.append((str(path.relative_to(site)), link, f"no id {fragment!r}"))
    return broken


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print("usage: python docs/check_links.py BUILT_SITE_DIR", file=sys.stderr)
        return 2
    site = Path(argv[0])
    broken = broken_links(site)
    for page, link, why in broken:
        print(f"{page}: {link}: {why}")
    count = sum(1 for _ in site.rglob("*.html"))
    print(f"{count} pages, {len(broken)} broken internal links")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
