"""Controllers designed on reduced models, closed around the full models (issue 11).

``design``      LQG (continuous), discrete LQG at a sample time, with the margin alpha
``mpc``         casadi MPC with input bounds (QP: osqp or qpOASES)
``closedloop``  close a controller around a plant: stability, cost, spillover
``grid``        design on a reduced model and close around the full model over a grid of angles
``lqg_bt``      LQG balanced truncation (registered reduction method ``"lqg_bt"``)
``store``       the designed controllers as NetCDF
"""

from flexred.reduction.control.closedloop import ClosedLoop, ModeSpillover, close_loop, spillover
from flexred.reduction.control.design import Controller, LQGWeights, design_dlqg, design_lqg
from flexred.reduction.control.mpc import MPC, design_mpc

__all__ = [
    "ClosedLoop",
    "Controller",
    "LQGWeights",
    "MPC",
    "ModeSpillover",
    "close_loop",
    "design_dlqg",
    "design_lqg",
    "design_mpc",
    "spillover",
]
