"""Chapter 3: the two-stage LQR tracker along the chapter-2 references (its figures in figures.py).

The study is ``study.py`` (``NAME``, ``TITLE``, ``run``, ``main``); ``python -m studies.chapter3``
runs it alone.
"""
