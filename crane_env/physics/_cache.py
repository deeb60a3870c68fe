"""Guard against stale numba caches.

numba's on-disk cache (``cache=True``) is invalidated by a change of the decorated function's own
file only; the integrators inline the equations of motion from ``equations.py``, so an edit there
would leave stale machine code behind (wrong results or a crash). Before the kernels are imported,
this hashes every kernel source file and clears the cache when the hash differs from the one
recorded beside the cache.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent.parent  # crane_env/


def clear_stale_numba_cache() -> None:
    """Hash every module of crane_env with compiled functions (kernels elsewhere, e.g. the
    environments', inline the physics kernels too) and clear all of crane_env's numba caches when
    the hash changes. A relocated cache (NUMBA_CACHE_DIR) is left to its owner."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    digest = hashlib.sha256()
    for p in sorted(_PACKAGE.rglob("*.py")):
        text = p.read_bytes()
        if b"@njit" in text:
            digest.update(p.relative_to(_PACKAGE).as_posix().encode())
            digest.update(text)
    key = digest.hexdigest()
    marker = _PACKAGE / "__pycache__" / "kernels.sha256"
    try:
        if marker.exists() and marker.read_text().strip() == key:
            return
        for f in list(_PACKAGE.rglob("__pycache__/*.nbi")) + list(_PACKAGE.rglob("__pycache__/*.nbc")):
            f.unlink(missing_ok=True)
        marker.parent.mkdir(exist_ok=True)
        marker.write_text(key)
    except OSError:
        # read-only installation: nothing can go stale there
        pass
