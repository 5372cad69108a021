"""Compile small CasADi functions to C once and cache the shared library on disk.

The collocation's per-interval functions (defects, their Jacobian and the Lagrangian's Hessian
for one interval) are a few thousand operations each and do not depend on the grid size, so
they are compiled once per model (a few seconds with gcc) and reused by every grid, every
solve and every later session. The cache key is a hash of the generated C source, so a changed
model gets its own library. Set ``KICKLIB_CACHE_DIR`` to move the cache (default
``~/.cache/kicklib``); without a C compiler the functions run in CasADi's virtual machine.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

COMPILE_FLAGS = ("-O1", "-fPIC", "-shared")


def cache_dir() -> Path:
    path = Path(os.environ.get("KICKLIB_CACHE_DIR", Path.home() / ".cache" / "kicklib"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else gcc or cc on the PATH), or None."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return name
    return None


def compiled(functions: list[ca.Function], stem: str) -> list[ca.Function]:
    """The ``functions`` compiled into one cached shared library and loaded as externals,
    in the same order; the functions themselves when no compiler is available."""
    cc = compiler()
    if cc is None:
        return list(functions)
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            gen = ca.CodeGenerator(f"{stem}.c")
            for fn in functions:
                gen.add(fn)
            gen.generate()
            source = Path(tmp, f"{stem}.c").read_text()
        finally:
            os.chdir(cwd)
        digest = hashlib.sha256((source + " ".join(COMPILE_FLAGS) + cc).encode()).hexdigest()
        lib = cache_dir() / f"{stem}_{digest[:16]}.so"
        if not lib.exists():
            c_file = Path(tmp, f"{stem}.c")
            partial = lib.with_suffix(f".{os.getpid()}.tmp")
            result = subprocess.run([cc, *COMPILE_FLAGS, str(c_file), "-o", str(partial)],
                                    capture_output=True, text=True)
            if result.returncode != 0:
                raise RuntimeError(f"compiling {stem} with {cc} failed:\n{result.stderr[-2000:]}")
            os.replace(partial, lib)             # atomic: a parallel run sees all or nothing
    return [ca.external(fn.name(), str(lib)) for fn in functions]
