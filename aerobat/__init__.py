"""aerobat: apprenticeship learning for autonomous helicopter aerobatics.

After Coates, Abbeel & Ng, "Apprenticeship Learning for Helicopter Control".
The world (``aerobat.sim``) and the learning side (estimation, model,
trajectory, control) meet only through flight logs and the plant interface
(``aerobat.plant``).
"""

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


def _source_hash() -> str:
    """16 hex digits over every module of the package (names and bytes)."""
    h = hashlib.blake2b(digest_size=8)
    root = Path(__file__).resolve().parent
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _key_numba_cache() -> None:
    """Point Numba's on-disk cache at a directory keyed by the whole package source.

    Numba invalidates a cached kernel only when the kernel's own file changes, but
    our kernels inline njit functions from other modules (geometry, rotor, ...): an
    edit there would otherwise leave stale machine code in use. A user-set
    ``NUMBA_CACHE_DIR`` is respected.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    os.environ["NUMBA_CACHE_DIR"] = str(base / "aerobat" / "numba" / _source_hash())
    import sys

    if "numba" in sys.modules:  # imported before us: make it re-read the variable
        sys.modules["numba"].config.reload_config()


_key_numba_cache()
