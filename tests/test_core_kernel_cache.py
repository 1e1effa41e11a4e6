"""The compiled kernels' on-disk cache goes stale with any module of the core, not with batch.py alone."""

from __future__ import annotations

import shutil

import pytest
from numba.core.caching import InTreeCacheLocator

from colpitts_core import batch
from colpitts_core.kernel_cache import PACKAGE_DIR, PackageStampLocator

KERNELS = [batch._tss_kernel, batch._master_trajectory]


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.py_func.__name__)
def test_the_kernels_cache_is_stamped_with_the_package(kernel):
    assert isinstance(kernel._cache._impl.locator, PackageStampLocator)


@pytest.mark.parametrize("dependency", ["model.py", "control.py", "stepper.py", "batch.py"])
def test_editing_a_module_the_kernel_compiles_changes_its_stamp(tmp_path, dependency):
    copy = tmp_path / "colpitts_core"
    shutil.copytree(PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    kernel, source = batch._tss_kernel.py_func, str(copy / "batch.py")
    ours = PackageStampLocator.from_function(kernel, source)
    numbas = InTreeCacheLocator.from_function(kernel, source)
    before = ours.get_source_stamp(), numbas.get_source_stamp()
    edited = copy / dependency
    edited.write_text(edited.read_text().replace("    return", "    # edited\n    return", 1))
    after = ours.get_source_stamp(), numbas.get_source_stamp()
    assert after[0] != before[0]
    # numba's own stamp sees batch.py only: the hazard this locator removes.
    assert (after[1] != before[1]) == (dependency == "batch.py")
    # The cache stays where numba keeps it.
    assert ours.get_cache_path() == numbas.get_cache_path()


def test_functions_outside_the_core_keep_numbas_own_locators(tmp_path):
    module = tmp_path / "elsewhere.py"
    module.write_text("def f():\n    return 1\n")
    assert PackageStampLocator.from_function(batch._tss_kernel.py_func, str(module)) is None
