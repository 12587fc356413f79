"""One script per experiment of the paper (and beyond); ``python -m studies`` runs them all.

``STUDIES`` lists them in run order: (name, module). Each module follows the
contract of ``studies.common``; names starting with ``bench_`` are benchmarks,
which the main job runs in their quick mode.
"""

STUDIES: list[tuple[str, str]] = [
    ("chapter2", "studies.chapter2"),
    ("chapter3", "studies.chapter3"),
    ("chapter4", "studies.chapter4"),
    ("beyond", "studies.beyond"),
    ("compare", "studies.compare"),
    ("bench_trajopt", "studies.bench_trajopt"),
    ("bench_monte_carlo", "studies.bench_monte_carlo"),
    ("bench_abcd", "studies.bench_abcd"),
    ("bench_plants", "studies.bench_plants"),
]
