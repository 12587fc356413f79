"""What every study and benchmark shares, one module per concept.

``config`` (StudyConfig), ``results`` (StudyResult, Table, Check), ``cli`` (``run_study``,
``study_main``: a study's command line), ``environment`` (executor flags, logging),
``metadata`` (versions, machine, resident memory), ``run_directory`` (one fresh directory
per main-job run), ``report`` (report.md, report.html, the README's results block),
``console`` (progress bars), ``formatting`` (numbers and units in tables), ``animations``
(recording Meshcat replays), ``abcd_case_run`` with ``abcd_case_measure`` (one ABCD case
timed in a fresh process: chapter 4 and the ABCD benchmark).
"""
