"""Beyond the paper: the cart-pole of cart_pole.sdf (tracker, region of attraction, a 4-D
abstraction), the acrobot twice, the quadrotor.

The study is ``study.py`` (``NAME``, ``TITLE``, ``run``, ``main``); ``python -m studies.beyond``
runs it alone.
"""
