"""Chapter 2: trajectory optimization of the paper's three problems by collocation and multiple
shooting.

The study is ``study.py`` (``NAME``, ``TITLE``, ``run``, ``main``); ``python -m studies.chapter2``
runs it alone.
"""
