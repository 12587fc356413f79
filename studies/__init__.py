"""One script per experiment of the paper (and beyond); ``python -m studies`` runs them all.

``STUDIES`` lists them in run order: (name, module). Each module follows the
contract of ``studies.common``.
"""

STUDIES: list[tuple[str, str]] = []
