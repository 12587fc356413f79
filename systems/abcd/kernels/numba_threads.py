"""numba's threads for the compiled kernels: a fork-safe layer, one parallel launch at a time.

numba picks GNU OpenMP when it finds it, and a process that forks after an OpenMP parallel
region kills any child that starts one ("fork() called from a process already using GNU
OpenMP"), which breaks fork-based worker pools (Linux's default for ProcessPoolExecutor).
Unless the user chose a layer (``NUMBA_THREADING_LAYER``), the kernels use numba's own
``workqueue`` layer, which survives fork. That layer does not allow two launches at once,
so every parallel kernel call holds ``PARALLEL_LOCK`` (threads of a ThreadPoolExecutor then
take turns; each launch uses every core anyway).
"""

import os
import threading

import numba

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

PARALLEL_LOCK = threading.RLock()
"""Held around every call of a ``parallel=True`` kernel."""
