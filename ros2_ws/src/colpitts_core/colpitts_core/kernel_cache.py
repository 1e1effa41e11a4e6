"""numba's on-disk cache of the compiled kernels, kept fresh when any module of the core changes.

numba keys a cached function (``cache=True``) on the source of the file that defines it, and nothing else: the
batch kernel (``colpitts_core.batch``) compiles ``rk4_step``, ``derivatives``, ``nonlinearity`` and the control law
from stepper.py, model.py and control.py into itself, so an edit there left the stale compiled kernel in use, its
old arithmetic with the new code's name. ``PackageStampLocator`` finds the cache where numba would (the same
directory and file names: ``NUMBA_CACHE_DIR``, the ``__pycache__`` beside the source, or the user-wide one), but
stamps it with the contents of every module of the package (its top-level ``*.py`` files): any edit to the core
compiles the kernels afresh. Every module rather than the ones the kernel calls today, so that a call added later
is covered without a list to keep up. Functions outside the package are left to numba's own locators.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba.core.caching import CacheImpl, _CacheLocator

PACKAGE_DIR = Path(__file__).resolve().parent


def package_stamp(package_dir: Path) -> str:
    """A digest of the names and contents of the top-level ``*.py`` files of ``package_dir``."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


class PackageStampLocator(_CacheLocator):
    """numba's own locator for a function of the package (where its cache lives), with the package's stamp."""

    def __init__(self, inner: _CacheLocator, package_dir: Path) -> None:
        self._inner, self._package_dir = inner, package_dir

    @classmethod
    def from_function(cls, py_func, py_file):
        package_dir = Path(py_file).resolve().parent
        if not (package_dir / "kernel_cache.py").is_file() or package_dir.name != PACKAGE_DIR.name:
            return None  # not a module of colpitts_core (of this copy or of another): numba's own locators
        for locator_class in CacheImpl._locator_classes:
            if locator_class is not cls and (inner := locator_class.from_function(py_func, py_file)) is not None:
                return cls(inner, package_dir)
        return None

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        return self._inner.get_cache_path()

    def get_source_stamp(self) -> str:
        return package_stamp(self._package_dir)

    def get_disambiguator(self) -> str:
        return self._inner.get_disambiguator()


def stamp_with_the_package() -> None:
    """Make numba use ``PackageStampLocator`` for the package's cached functions (before they are decorated)."""
    if PackageStampLocator not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, PackageStampLocator)
