"""Checks every local link of the built HTML site: the file exists and so does the anchor.

Usage: ``python docs/check_links.py docs/_build/html``. External links (http, https,
mailto) are not followed (the build runs offline); Sphinx's nitpicky mode already fails on
unresolved cross-references, and this catches what it cannot see (raw links in Markdown,
images, links into generated gallery pages). Exits 1 and lists the broken links.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        for key in ("id", "name"):
            if a.get(key):
                self.ids.add(str(a[key]))
        for key in ("href", "src"):
            if a.get(key) and not (tag == "link" and key == "href" and a.get("rel") == "preconnect"):
                self.links.append(str(a[key]))


def check(root: Path) -> list[str]:
    pages: dict[Path, _Page] = {}
    for f in sorted(root.rglob("*.html")):
        if "_static" in f.relative_to(root).parts:  # theme templates, not pages
            continue
        p = _Page()
        p.feed(f.read_text(encoding="utf-8", errors="replace"))
        pages[f.resolve()] = p
    broken = []
    for f, page in pages.items():
        for link in page.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith(("mailto:", "javascript:", "data:")):
                continue
            target = (f.parent / unquote(parts.path)).resolve() if parts.path else f
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{f.relative_to(root.resolve())}: {link} (no such file)")
                continue
            if parts.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else set()
                if unquote(parts.fragment) not in ids:
                    broken.append(f"{f.relative_to(root.resolve())}: {link} (no such anchor)")
    return broken


def main() -> int:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/_build/html")
    if not (root / "index.html").exists():
        print(f"check_links: {root}/index.html not found; build the site first", file=sys.stderr)
        return 2
    broken = check(root)
    n = sum(1 for f in root.rglob("*.html") if "_static" not in f.relative_to(root).parts)
    for b in broken:
        print(f"broken link: {b}")
    print(f"check_links: {n} pages, {len(broken)} broken local links")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
