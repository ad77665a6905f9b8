"""Parameters -> the controller kernel's gain row."""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.parameters import Parameters
from sitl.autopilot.setpoint import (
    G_ATT_P, G_DIM, G_POS_P, G_RATE_D, G_RATE_I, G_RATE_INT_LIM, G_RATE_MAX, G_RATE_P,
    G_THR_MAX, G_THR_MIN, G_TILT_MAX, G_VEL_D, G_VEL_I, G_VEL_MAX_DN, G_VEL_MAX_UP,
    G_VEL_MAX_XY, G_VEL_P,
)

# parameters that feed the gain row; a change of any of them rebuilds it
GAIN_PARAMS = frozenset({
    "MC_ROLLRATE_P", "MC_PITCHRATE_P", "MC_YAWRATE_P", "MC_ROLLRATE_I", "MC_PITCHRATE_I",
    "MC_YAWRATE_I", "MC_ROLLRATE_D", "MC_PITCHRATE_D", "MC_YAWRATE_D", "MC_RR_INT_LIM",
    "MC_PR_INT_LIM", "MC_YR_INT_LIM", "MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P", "MC_ROLLRATE_MAX",
    "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX", "MPC_XY_P", "MPC_Z_P", "MPC_XY_VEL_P_ACC",
    "MPC_Z_VEL_P_ACC", "MPC_XY_VEL_I_ACC", "MPC_Z_VEL_I_ACC", "MPC_XY_VEL_D_ACC",
    "MPC_Z_VEL_D_ACC", "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN",
    "MPC_TILTMAX_AIR", "MPC_THR_MIN", "MPC_THR_MAX",
})


def gains_row(p: Parameters) -> np.ndarray:
    """The G_DIM gain row of one vehicle's parameters (angles converted to radians)."""
    g = np.zeros(G_DIM)
    g[G_RATE_P] = (p["MC_ROLLRATE_P"], p["MC_PITCHRATE_P"], p["MC_YAWRATE_P"])
    g[G_RATE_I] = (p["MC_ROLLRATE_I"], p["MC_PITCHRATE_I"], p["MC_YAWRATE_I"])
    g[G_RATE_D] = (p["MC_ROLLRATE_D"], p["MC_PITCHRATE_D"], p["MC_YAWRATE_D"])
    g[G_RATE_INT_LIM] = (p["MC_RR_INT_LIM"], p["MC_PR_INT_LIM"], p["MC_YR_INT_LIM"])
    g[G_ATT_P] = (p["MC_ROLL_P"], p["MC_PITCH_P"], p["MC_YAW_P"])
    g[G_RATE_MAX] = np.radians(
        (p["MC_ROLLRATE_MAX"], p["MC_PITCHRATE_MAX"], p["MC_YAWRATE_MAX"]))
    g[G_POS_P] = (p["MPC_XY_P"], p["MPC_XY_P"], p["MPC_Z_P"])
    g[G_VEL_P] = (p["MPC_XY_VEL_P_ACC"], p["MPC_XY_VEL_P_ACC"], p["MPC_Z_VEL_P_ACC"])
    g[G_VEL_I] = (p["MPC_XY_VEL_I_ACC"], p["MPC_XY_VEL_I_ACC"], p["MPC_Z_VEL_I_ACC"])
    g[G_VEL_D] = (p["MPC_XY_VEL_D_ACC"], p["MPC_XY_VEL_D_ACC"], p["MPC_Z_VEL_D_ACC"])
    g[G_VEL_MAX_XY] = p["MPC_XY_VEL_MAX"]
    g[G_VEL_MAX_UP] = p["MPC_Z_VEL_MAX_UP"]
    g[G_VEL_MAX_DN] = p["MPC_Z_VEL_MAX_DN"]
    g[G_TILT_MAX] = math.radians(p["MPC_TILTMAX_AIR"])
    g[G_THR_MIN] = p["MPC_THR_MIN"]
    g[G_THR_MAX] = p["MPC_THR_MAX"]
    return g
