"""A sphinx-gallery image scraper for figures that pyplot does not know.

craneopt's plotting functions return a ``matplotlib.figure.Figure`` built without pyplot (no
global state), which the stock matplotlib scraper, reading pyplot's figure list, cannot
see. This one saves every such figure that a code block left in the example's globals
(directly or in a list/tuple/dict), once, in the order they were made.
"""

from __future__ import annotations

from typing import Any

from sphinx_gallery.scrapers import figure_rst


def _figures(value: Any) -> list[Any]:
    from matplotlib.figure import Figure

    if isinstance(value, Figure):
        return [value]
    if isinstance(value, (list, tuple)):
        return [f for v in value for f in _figures(v)]
    if isinstance(value, dict):
        return [f for v in value.values() for f in _figures(v)]
    return []


def unmanaged_figure_scraper(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
    seen: set[int] = set()
    found = []
    for value in block_vars["example_globals"].values():
        for fig in _figures(value):
            managed = getattr(fig.canvas, "manager", None) is not None  # pyplot's: the stock scraper's
            if id(fig) in seen or managed or getattr(fig, "_sg_scraped", False):
                continue
            seen.add(id(fig))
            found.append(fig)
    names = []
    for fig, path in zip(found, block_vars["image_path_iterator"]):
        fig.savefig(path, dpi=96)
        fig._sg_scraped = True
        names.append(path)
    return figure_rst(names, gallery_conf["src_dir"])
