"""One BLAS kernel for every process of a walk, so that a lockstep walk's bits do not depend on the shell.

numpy's OpenBLAS picks its kernel for the CPU at load time, or takes it from OPENBLAS_CORETYPE, and kernels round
differently: on an AVX-512 machine a segment started from a shell with OPENBLAS_CORETYPE=Haswell and one started
without it computed joint targets 1e-17 apart at the second tick, and the two walks then differed
(test_namespaces' hand-started segments; README "Results"). Importing this module before numpy sets
OPENBLAS_CORETYPE to Haswell (AVX2 + FMA) where the CPU has those and the variable is not set already (a user's
own choice stands). Every package of fcp_walker imports it first (their __init__), test/conftest.py too.
"""
import os

KERNEL = "Haswell"


def _cpu_has(*flags: str) -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    have = set(line.split(":", 1)[1].split())
                    return all(fl in have for fl in flags)
    except OSError:
        pass
    return False


def pin_blas_kernel() -> str:
    """Set OPENBLAS_CORETYPE (unless set) before numpy is loaded; returns the value in effect ('' for none)."""
    if "OPENBLAS_CORETYPE" not in os.environ and _cpu_has("avx2", "fma"):
        os.environ["OPENBLAS_CORETYPE"] = KERNEL
    return os.environ.get("OPENBLAS_CORETYPE", "")


pin_blas_kernel()
