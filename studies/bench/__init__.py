"""The benchmarks: ``trajopt`` (against plain Drake and CasADi, ``casadi_baseline``),
``monte_carlo``, ``abcd`` (with ``abcd_tables``), ``plants``, ``certificates`` and ``mpc``.
Each runs alone at full size (``python -m studies.bench.trajopt``); ``python -m studies.bench``
runs all six; the main job runs them in their quick mode. They share only the harness and the
library.
"""
