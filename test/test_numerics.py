"""fcp_common.numerics: every process of ours loads numpy's OpenBLAS with one kernel, whatever the shell set."""
import os
import subprocess
import sys

import pytest

from fcp_common import numerics

CODE = """
import ctypes, glob, os
import fcp_segment.node
import numpy
lib = glob.glob(os.path.join(os.path.dirname(numpy.__file__), "..", "numpy.libs", "libscipy_openblas*"))[0]
f = ctypes.CDLL(lib).scipy_openblas_get_corename64_
f.restype = ctypes.c_char_p
print(os.environ.get("OPENBLAS_CORETYPE", ""), f().decode())
"""


def _run(extra_env):
    env = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp"), **extra_env}
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root
    out = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


@pytest.mark.skipif(not numerics._cpu_has("avx2", "fma"), reason="the pinned kernel needs AVX2 and FMA")
def test_a_clean_environment_gets_the_pinned_kernel():
    assert _run({}) == ["Haswell", "Haswell"]


def test_a_users_own_choice_stands():
    assert _run({"OPENBLAS_CORETYPE": "Sandybridge"}) == ["Sandybridge", "Sandybridge"]
