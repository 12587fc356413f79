"""What every study's output records about where it ran: seed, package versions, machine,
and the process's resident memory (now and at its peak)."""

from __future__ import annotations

import os
import platform
import resource
import time
from importlib.metadata import PackageNotFoundError, version


def environment_metadata(seed: int) -> dict:
    """Seed, package versions and machine, recorded in every study's output."""
    versions = {"python": platform.python_version()}
    for package in ("drake", "numpy", "matplotlib"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = "not installed"
    try:
        pages = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        memory_gb = round(pages / 2**30, 1)
    except (ValueError, OSError, AttributeError):
        memory_gb = None
    machine = {
        "platform": platform.platform(),
        "processor": _cpu_model(),
        "cpus": os.cpu_count(),
        "memory_gb": memory_gb,
    }
    return {
        "seed": int(seed),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": versions,
        "machine": machine,
    }


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _status_mb(field: str) -> float | None:
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith(field):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, in MB.

    Reads VmHWM (the high-water mark of this address space, reset by exec) from
    /proc/self/status. ru_maxrss is not used on Linux: it survives fork + exec,
    so a benchmark child started by a large parent would report the parent's size.
    """
    peak = _status_mb("VmHWM:")
    if peak is not None:
        return peak
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def resident_mb() -> float:
    """Resident memory of this process now, in MB (VmRSS; nan where /proc is missing).

    The benchmarks read it once the interpreter, Drake and the compiled kernels are
    loaded, so that a peak can be set beside what the process held before the work.
    """
    now = _status_mb("VmRSS:")
    return float("nan") if now is None else now
