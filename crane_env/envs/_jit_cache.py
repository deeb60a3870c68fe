"""Keep numba's on-disk cache of this package's kernels in step with the physics sources.

``cache=True`` only notices changes of the file a function is defined in, not of the functions it
calls from other files (numba's documented limitation). The kernels here inline the physics core's
``step_period`` and equations, so after a change of :mod:`crane_env.physics` (or of a sibling module
here) the cached machine code would silently run the old physics. Before any kernel is compiled,
this compares a hash of those sources with the one stored beside the cache and, when it differs,
removes this package's cache files so that numba compiles afresh.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def refresh() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return  # a relocated cache is the user's to manage
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for folder in (here.parent / "physics", here):
        for src in sorted(folder.glob("*.py")):
            text = src.read_bytes()
            if b"@njit" in text:  # only modules with compiled functions matter
                digest.update(src.name.encode())
                digest.update(text)
    stamp = digest.hexdigest()
    cache_dir = here / "__pycache__"
    stamp_file = cache_dir / "sources.sha256"
    try:
        if stamp_file.read_text() == stamp:
            return
    except OSError:
        pass
    try:
        cache_dir.mkdir(exist_ok=True)
        for pattern in ("*.nbi", "*.nbc"):
            for f in cache_dir.glob(pattern):
                f.unlink(missing_ok=True)
        stamp_file.write_text(stamp)
    except OSError:
        pass  # read-only install: numba then caches elsewhere or not at all
