"""The comparison study: two-stage LQR trackers against abstraction-based controllers on the same
tube cases.

The study is ``study.py`` (``NAME``, ``TITLE``, ``run``, ``main``); ``python -m studies.compare``
runs it alone.
"""
