"""Generated numba modules on disk: one file per text, named by its hash, cached by numba.

Both compiled paths of the toolkit -- the abstraction kernel
(:mod:`systems.abcd.kernels.compiled_field`) and the trajectory-optimization dynamics
(:mod:`systems.trajopt.compiled_dynamics`) -- write a plant's generated text as a
module into the kernel directory and import it from there, so that numba's
``cache=True`` keeps the machine code beside the file: the compile cost (seconds)
is paid once per plant and machine, not per process. The directory is
``$DGC_KERNEL_DIR``, else ``$XDG_CACHE_HOME/drake-guaranteed-control/kernels``
(default ``~/.cache/...``), else a per-user directory under the system's
temporary directory when neither is writable.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

_MODULES: dict[str, object] = {}
"""Generated modules loaded in this process, by module name."""


def kernel_directory() -> Path:
    """Where generated modules (and numba's cache of them) live; created if missing."""
    explicit = os.environ.get("DGC_KERNEL_DIR")
    if explicit:
        base = Path(explicit)
    else:
        cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        base = Path(cache) / "drake-guaranteed-control" / "kernels"
    try:
        base.mkdir(parents=True, exist_ok=True)
        if os.access(base, os.W_OK):
            return base
    except OSError:
        pass
    fallback = Path(tempfile.gettempdir()) / f"drake-guaranteed-control-kernels-{os.getuid()}"
    fallback.mkdir(parents=True, exist_ok=True)
    return fallback


def text_key(source: str) -> str:
    """A short hash naming a module (same text, same compiled code)."""
    return hashlib.sha256(source.encode()).hexdigest()[:20]


def load_module(prefix: str, key: str, source: str):
    """Import the generated module ``{prefix}_{key}`` (writing its file first if needed)."""
    name = f"{prefix}_{key}"
    module = _MODULES.get(name)
    if module is not None:
        return module
    path = kernel_directory() / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        # Written under another name and linked: a concurrent writer never leaves half a file,
        # and the first file stays (numba's cache is keyed on its time stamp).
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
            f.write(source)
        try:
            os.link(f.name, path)
        except FileExistsError:
            if path.read_text() != source:
                os.replace(f.name, path)
        finally:
            if os.path.exists(f.name):
                os.unlink(f.name)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache finds the module's globals by name
    spec.loader.exec_module(module)
    _MODULES[name] = module
    return module
