"""fcp_common: what every node of fcp_walker shares (no ROS import outside fcp_common.ros)."""
from . import numerics  # noqa: F401  - before numpy: one BLAS kernel (fcp_common.numerics)
