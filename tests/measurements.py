"""What reads as a measured figure in hand-written text: a time, a memory figure, a speed-up, a
date. Shared by the documentation test and the docstring test: measured figures live only in
generated output (the run directory, docs/results.md, the README's generated block)."""

import re

MEASUREMENT = re.compile(
    r"(?<![/.])\b\d+(?:\.\d+)?\s?(?:ms|us|µs|s|kB|MB|GB)\b(?![\w-])"  # a time or a memory figure
    r"|\b\d+(?:\.\d+)?x (?:faster|slower|the)\b"  # a speed-up
    r"|\b20\d\d-\d\d-\d\d\b")  # a date
TARGET = re.compile(r"(?:\b(?:target|within|budget|at most|than|t_f|t =|last)\b|<=|>=)[^.;]*\Z")
"""Words just before a figure that make it a requirement or a problem's data, not a measurement."""
TARGET_WINDOW = 24
"""Characters before a figure searched for those words."""


COMPUTE_MEASUREMENT = re.compile(
    r"(?<![/.])\b\d+(?:\.\d+)?\s?(?:ms|us|µs|kB|MB|GB)\b(?![\w-])"  # a compute time, memory
    r"|\b\d+(?:\.\d+)?x (?:faster|slower)\b"  # a speed-up
    r"|\b20\d\d-\d\d-\d\d\b")  # a date
"""For code: there seconds are mostly the problems' own data (horizons, sampling periods)."""


def measurements(text: str, pattern: re.Pattern = MEASUREMENT) -> list[str]:
    """The figures of ``text`` (outside code) that read as measurements, with their context."""
    found = []
    for match in pattern.finditer(text):
        before = text[max(0, match.start() - TARGET_WINDOW):match.start()]
        if not TARGET.search(before):
            found.append(text[max(0, match.start() - 40):match.end() + 10].replace("\n", " "))
    return found
