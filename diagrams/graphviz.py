"""Render a Drake diagram's structure: Graphviz when the ``dot`` binary is present."""

from __future__ import annotations

import logging
import shutil
import subprocess
from pathlib import Path

from pydrake.systems.framework import Diagram

from systems.validation import instance_of, positive_integer

_log = logging.getLogger(__name__)

INSTALL_HINT = (
    "Graphviz's `dot` is not installed, so the diagram is written as .dot text only; "
    "install it with `apt-get install graphviz` (Debian/Ubuntu) or `brew install graphviz`."
)


def dot_available() -> bool:
    return shutil.which("dot") is not None


def render_diagram(diagram: Diagram, path: str | Path, max_depth: int = 1) -> Path:
    """Write ``diagram``'s structure to ``path``.

    Writes ``<path>.dot`` always, and ``<path>.png`` when ``dot`` is on PATH.
    Returns the PNG path if it was rendered, else the .dot path (and logs how
    to install Graphviz).
    """
    instance_of(diagram, "render_diagram diagram", Diagram)
    max_depth = positive_integer(max_depth, "render_diagram max_depth")
    instance_of(path, "render_diagram path", (str, Path))
    base = Path(path).with_suffix("")
    base.parent.mkdir(parents=True, exist_ok=True)
    dot_path = base.with_suffix(".dot")
    dot_path.write_text(diagram.GetGraphvizString(max_depth=max_depth))
    if not dot_available():
        _log.warning(INSTALL_HINT)
        return dot_path
    png_path = base.with_suffix(".png")
    subprocess.run(["dot", "-Tpng", str(dot_path), "-o", str(png_path)], check=True)
    return png_path
