"""Chapter 4: abstraction-based control in a tube (its replays in animations.py).

The study is ``study.py`` (``NAME``, ``TITLE``, ``run``, ``main``); ``python -m studies.chapter4``
runs it alone.
"""
