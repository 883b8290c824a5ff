import fcp_common.numerics  # noqa: F401  - before numpy: one BLAS kernel for every process
