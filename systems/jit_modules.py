"""Generated numba modules on disk: one file per text, named by its hash, cached by numba.

Both compiled paths of the toolkit -- the abstraction kernel
(:mod:`systems.abcd.kernels.compiled_field`) and the trajectory-optimization dynamics
(:mod:`systems.trajopt.compiled_dynamics`) -- write a plant's generated text as a
module into the kernel directory and import it from there, so that numba's
``cache=True`` keeps the machine code beside the file (in its ``__pycache__``): the
compile cost is paid once per plant and machine, not per process. The directory is
``$DGC_KERNEL_DIR``, else ``$XDG_CACHE_HOME/drake-guaranteed-control/kernels``
(default ``~/.cache/...``), else ``$TMPDIR/drake-guaranteed-control-kernels-<uid>``
when the first choice cannot be created or written.

The cache must be private. numba's cache files are pickles, loaded unchecked by the
next process that compiles the same function, so whoever can write into the
directory can run code in every later solve. The directory is therefore created
with mode 0700 (each level the toolkit creates), and on every use (see
:func:`private_cache_problem`) it must be a real directory, not a symbolic link,
owned by this user and writable by nobody else (the temporary fallback: no access
for anyone else at all); every directory above it must be owned by this user or
root and writable by nobody else unless sticky (``/tmp``); numba's ``__pycache__``
inside, the module file and numba's files of that module must be owned by this
user, writable by nobody else and not links. A directory that fails is refused,
with a logged warning that names it and the fix, and the module is compiled in
memory instead (every ``cache=True`` of its decorators set to ``False``): correct
and as fast once compiled, but compiled anew in each process.

``NUMBA_CACHE_DIR``, when set, is where numba keeps the cache of every function
instead (numba's own setting): it is the user's to keep private.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import linecache
import logging
import os
import stat
import sys
import tempfile
import types
from pathlib import Path

_log = logging.getLogger(__name__)

_MODULES: dict[str, object] = {}
"""Generated modules loaded in this process, by module name."""

_WARNED: set[str] = set()
"""Refusals already logged in this process (one warning per directory and reason)."""

_FALLBACK_PREFIX = "drake-guaranteed-control-kernels-"


def _candidate() -> tuple[Path, str]:
    """The directory asked for and where the request comes from (for the warning)."""
    explicit = os.environ.get("DGC_KERNEL_DIR")
    if explicit:
        return Path(os.path.abspath(explicit)), "DGC_KERNEL_DIR"
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(os.path.abspath(cache)) / "drake-guaranteed-control" / "kernels", "the default"


def _fallback() -> Path:
    return Path(tempfile.gettempdir()) / f"{_FALLBACK_PREFIX}{os.getuid()}"


def _make_private(path: Path) -> None:
    """Create ``path`` and every missing level above it with mode 0700 (no chmod of what
    exists: an existing directory is checked, never repaired)."""
    missing = []
    level = path
    while not os.path.lexists(level):
        missing.append(level)
        level = level.parent
    for level in reversed(missing):
        try:
            os.mkdir(level, 0o700)
        except FileExistsError:
            pass  # a concurrent process made it; the check that follows judges it


def _ancestor_problem(path: Path) -> str | None:
    """Why a directory above the cache lets another user replace it (None if none does)."""
    uid = os.getuid()
    seen = []
    for chain in (path, Path(os.path.realpath(path))):
        seen.extend(reversed(chain.parents))
    for level in dict.fromkeys(seen):
        try:
            info = os.stat(level)
        except OSError as error:
            return f"{level} cannot be read ({error.strerror})"
        if info.st_uid not in (0, uid):
            return f"{level} above it belongs to another user (uid {info.st_uid})"
        if info.st_mode & 0o022 and not info.st_mode & stat.S_ISVTX:
            return f"{level} above it is writable by other users (mode {info.st_mode & 0o777:o})"
    return None


def _entry_problem(path: Path, directory: bool, foreign_bits: int) -> str | None:
    """Why ``path`` (looked at itself, never through a link) is not this user's own."""
    info = os.lstat(path)
    mode = info.st_mode
    if stat.S_ISLNK(mode):
        return f"{path} is a symbolic link"
    if directory and not stat.S_ISDIR(mode):
        return f"{path} is not a directory"
    if not directory and not stat.S_ISREG(mode):
        return f"{path} is not a regular file"
    if info.st_uid != os.getuid():
        return f"{path} belongs to another user (uid {info.st_uid}, not {os.getuid()})"
    if mode & foreign_bits:
        who = "readable or writable" if foreign_bits == 0o077 else "writable"
        return f"{path} is {who} by other users (mode {mode & 0o777:o})"
    return None


def private_cache_problem(path: Path, fallback: bool = False) -> str | None:
    """Why the kernel directory ``path`` is not private (None if it is): a real directory
    owned by this user, writable by nobody else (``fallback``: no access for anyone else),
    below directories no other user can change, with a ``__pycache__`` (if any) of the same
    kind. Reads the file system each call: the answer of the moment of use."""
    try:
        problem = _entry_problem(path, True, 0o077 if fallback else 0o022)
        if problem is None:
            problem = _ancestor_problem(path)
        if problem is None and os.path.lexists(path / "__pycache__"):
            problem = _entry_problem(path / "__pycache__", True, 0o022)
    except OSError as error:
        return f"{path} cannot be inspected ({error.strerror})"
    return problem


def module_files_problem(directory: Path, name: str) -> str | None:
    """Why the module file ``name.py`` or numba's files of it in ``directory/__pycache__``
    are not this user's own (None if they are, or do not exist yet)."""
    try:
        files = [directory / f"{name}.py"]
        cache = directory / "__pycache__"
        if os.path.isdir(cache) and not os.path.islink(cache):
            files += [cache / entry for entry in os.listdir(cache)
                      if entry.startswith(f"{name}.")]
        for path in files:
            if os.path.lexists(path):
                problem = _entry_problem(path, False, 0o022)
                if problem is not None:
                    return problem
    except OSError as error:
        return f"{directory} cannot be inspected ({error.strerror})"
    return None


def _refuse(path: Path, origin: str, problem: str, fix: str | None = None) -> None:
    """Log (once per process and problem) why ``path`` is not used, and how to fix it."""
    if problem in _WARNED:
        return
    _WARNED.add(problem)
    if fix is None and origin == "DGC_KERNEL_DIR":
        fix = ("set DGC_KERNEL_DIR to a directory of your own that only you can write "
               "(mkdir -m 700 DIR), or unset it")
    elif fix is None:
        fix = (f"remove {path} if you did not make it, or make it yours and private "
               f"(chmod 700 {path})")
    _log.warning("kernel cache %s (%s) refused: %s; numba's cache files there could run "
                 "another user's code. Compiling kernels in memory, without a cache; to fix: "
                 "%s.", path, origin, problem, fix)


def _usable(path: Path) -> bool:
    """Created (0700) if missing and writable by this process."""
    try:
        _make_private(path)
    except OSError:
        return False
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def kernel_directory() -> Path | None:
    """The private directory for generated modules and numba's cache of them (created 0700
    if missing), or None when the one to use is not private or not writable: the refusal is
    logged and the caller compiles without a cache."""
    path, origin = _candidate()
    fallback = False
    if not _usable(path):
        path, origin, fallback = _fallback(), "the temporary fallback", True
        if not _usable(path) and not os.path.lexists(path):
            problem = f"neither {_candidate()[0]} nor {path} can be created"
            if problem not in _WARNED:
                _WARNED.add(problem)
                _log.warning("no kernel cache: %s; compiling kernels in memory, without a "
                             "cache (set DGC_KERNEL_DIR to a private directory to keep one)",
                             problem)
            return None
    problem = private_cache_problem(path, fallback)
    if problem is None and not os.access(path, os.W_OK | os.X_OK):
        problem = f"{path} is not writable"
    if problem is not None:
        _refuse(path, origin, problem)
        return None
    return path


def text_key(source: str) -> str:
    """A short hash naming a module (same text, same compiled code)."""
    return hashlib.sha256(source.encode()).hexdigest()[:20]


def without_cache(source: str) -> str:
    """``source`` with every ``cache=...`` keyword of a decorator call set to ``False``."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            for decorator in node.decorator_list:
                if isinstance(decorator, ast.Call):
                    for keyword in decorator.keywords:
                        if keyword.arg == "cache":
                            keyword.value = ast.Constant(False)
    return ast.unparse(tree) + "\n"


def _write(path: Path, source: str) -> None:
    # Written under another name and linked: a concurrent writer never leaves half a file,
    # and the first file stays (numba's cache is keyed on its time stamp).
    with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
        f.write(source)
    try:
        os.link(f.name, path)
    except FileExistsError:
        if _read(path) != source:
            os.replace(f.name, path)
    finally:
        if os.path.exists(f.name):
            os.unlink(f.name)


def _read(path: Path) -> str | None:
    """The text of the regular file ``path`` (never through a link), None if absent."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except FileNotFoundError:
        return None
    with os.fdopen(fd, encoding="utf-8") as f:
        return f.read()


def _in_memory(name: str, source: str) -> types.ModuleType:
    """The module compiled from its text with numba's cache off; no file is read or written."""
    filename = f"<generated module {name}>"
    text = without_cache(source)
    linecache.cache[filename] = (len(text), None, text.splitlines(True), filename)
    module = types.ModuleType(name)
    sys.modules[name] = module
    exec(compile(text, filename, "exec"), module.__dict__)
    return module


def _from_file(name: str, path: Path) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache finds the module's globals by name
    spec.loader.exec_module(module)
    return module


def load_module(prefix: str, key: str, source: str):
    """Import the generated module ``{prefix}_{key}``: from the private kernel directory
    (writing its file first if needed), else compiled in memory without numba's cache."""
    name = f"{prefix}_{key}"
    module = _MODULES.get(name)
    if module is not None:
        return module
    directory = kernel_directory()
    if directory is not None:
        problem = module_files_problem(directory, name)
        if problem is not None:
            _refuse(directory, "the kernel directory", problem,
                     f"remove {directory / name}.py and {directory / '__pycache__' / name}.*")
            directory = None
    if directory is None:
        module = _in_memory(name, source)
    else:
        path = directory / f"{name}.py"
        if _read(path) != source:
            _write(path, source)
        module = _from_file(name, path)
    _MODULES[name] = module
    return module
