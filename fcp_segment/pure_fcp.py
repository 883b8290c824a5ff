"""The baseline the paper compares against: pure FCP gait control with passive intersegment joints (its ref. [6]).

The paper says of [6] only that x_4* "is calculated so as to follow a predefined line without considering the
consistency of the movements among legs and bodies" (Sec. 2.2), and that such a robot with passive intersegment
joints could not traverse the stairs of Fig. 9b (Sec. 4.2). What we assume (README, "The passive baseline"): the
FCP automaton, the CPs and eq. 17 (the desired body centre f(u(s, t)) in the CP frame) stay, and the desired body
orientation is simply the tangent frame of f at u(s, t) (x along the tangent, y horizontal: no roll), taken from
the plan — not eq. 19-29, which derive it from the joint and the gyro so that legs and joint agree. The joints
are not commanded (the bridge's motors are off).
"""
import numpy as np

from fcp_common.trajectory import body_rotation


def pure_fcp_posture(R_c_g: np.ndarray, tangent) -> np.ndarray:
    """^{B*}_{C_i}R (3, 3) of [6]'s desired body: the tangent frame of f (trajectory.body_rotation, ^G_{B*}R)
    seen from the CP frame, R_c_g = ^{C_i}_G R (the plan's CP frame): ^{B*}_{C_i}R = (^{C_i}_G R ^G_{B*}R)^T."""
    return (np.asarray(R_c_g, dtype=float) @ body_rotation(tangent)).T
