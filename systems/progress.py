"""The progress callback of long library work, defined once for every stage.

Library code does not print. A function that runs long (a multi-start, an
abstraction, a synthesis, a Monte-Carlo batch) takes ``progress``, a
:data:`ProgressCallback` or None, and calls it as ``progress(label, done,
total)`` as the work advances: ``label`` names the step, ``done`` of ``total``
units are finished (``0 <= done <= total``). The studies turn it into a
progress bar; None reports nothing.
"""

from __future__ import annotations

from collections.abc import Callable

ProgressCallback = Callable[[str, int, int], None]
"""progress(label, done, total): called by long library work; None reports nothing."""
