"""Why a synthesis wins too little, and what a suggested change is worth.

diagnosis (``diagnose_synthesis``: the report and its messages), measures (post statistics,
tube connectivity, the initial state's cell), rules (which parameter binds and the
suggestions), tuning (``measure_suggestion``: the measured effect of a suggested change).
"""
