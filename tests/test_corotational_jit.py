"""The co-rotational kernels' compilation: one cache family over their files.

A compiled kernel holds the machine code of the kernels it calls, and numba checks a cached
function against its own file only; a change to any file of the family must therefore
invalidate every kernel's cache (as when the kernels were one file).
"""

from __future__ import annotations

import inspect
import re
import shutil
from pathlib import Path

import pytest

from beaksense.sim import corotational_band, corotational_geometry, corotational_jit
from beaksense.sim import corotational_kernel as ck
from beaksense.sim.corotational_jit import FAMILY_FILES, HAVE_NUMBA, family_digest
from beaksense.sim.corotational_numpy import python_original

SIM_DIR = Path(corotational_jit.__file__).resolve().parent
KERNEL_MODULES = (ck, corotational_band, corotational_geometry)


def test_every_module_that_compiles_kernels_is_in_the_family():
    users = {
        path.name
        for path in SIM_DIR.glob("*.py")
        if re.search(r"^from beaksense\.sim\.corotational_jit import", path.read_text(), re.M)
    }
    assert users | {"corotational_jit.py"} == set(FAMILY_FILES)


def test_the_family_digest_changes_with_any_file_of_the_family(tmp_path):
    for name in FAMILY_FILES:
        shutil.copy(SIM_DIR / name, tmp_path / name)
    base = family_digest(tmp_path)
    assert base == family_digest()
    for name in FAMILY_FILES:
        path = tmp_path / name
        text = path.read_bytes()
        path.write_bytes(text + b"\n# edited\n")
        assert family_digest(tmp_path) != base, name
        path.write_bytes(text)
    assert family_digest(tmp_path) == base


def kernels():
    return [
        (f"{m.__name__}.{name}", obj)
        for m in KERNEL_MODULES
        for name, obj in vars(m).items()
        if hasattr(obj, "py_func") and getattr(obj.py_func, "__module__", None) == m.__name__
    ]


def test_the_kernels_keep_their_plain_python_functions():
    found = kernels() if HAVE_NUMBA else []
    for label, disp in found:
        assert inspect.isfunction(disp.py_func), label
        assert python_original(disp) is disp.py_func, label
    if HAVE_NUMBA:
        names = {label.rsplit(".", 1)[1] for label, _ in found}
        assert {"run_steps", "assemble", "band_cholesky", "closest_point"} <= names


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
def test_every_kernel_cache_is_stamped_with_the_family_digest():
    found = kernels()
    assert len(found) == 12
    for label, disp in found:
        stamp = disp._cache._cache_file._source_stamp
        assert stamp[1] == family_digest(), label
