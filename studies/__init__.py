"""One package per experiment of the paper (and beyond); ``python -m studies`` runs them all.

``harness/`` is what every study shares (configuration, results and tables, the command
line, run directory, report, console, formatting, environment, metadata, animation
recording); ``chapter2/``, ``chapter3/``, ``chapter4/``, ``beyond/`` and ``compare/`` are
the studies, each with its parts and figures and runnable alone (``python -m
studies.chapter2``); ``bench/`` holds the benchmarks (``python -m studies.bench.trajopt``).
A study imports the harness and the library, never another study or a benchmark.

``STUDIES`` lists them in run order: (name, module). Each module follows the
contract of ``studies.harness.cli``; names starting with ``bench_`` are benchmarks,
which the main job runs in their quick mode.
"""

STUDIES: list[tuple[str, str]] = [
    ("chapter2", "studies.chapter2.study"),
    ("chapter3", "studies.chapter3.study"),
    ("chapter4", "studies.chapter4.study"),
    ("beyond", "studies.beyond.study"),
    ("compare", "studies.compare.study"),
    ("bench_trajopt", "studies.bench.trajopt"),
    ("bench_monte_carlo", "studies.bench.monte_carlo"),
    ("bench_abcd", "studies.bench.abcd"),
    ("bench_plants", "studies.bench.plants"),
    ("bench_certificates", "studies.bench.certificates"),
    ("bench_mpc", "studies.bench.mpc"),
]
