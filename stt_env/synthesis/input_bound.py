"""Tubes the STT law can follow inside the action bounds: a sufficient condition on tube slopes.

For a first-order model ``ydot = R(phi) u + w`` (omni: ``u`` the position input turned by the
fixed quarter turn c, ``phi = theta - c`` the heading error; a model without heading has
phi = 0) with ``|u_i| <= U`` and ``|w_i| <= w`` per component: when agent j's output
reaches its lower boundary in dimension i, the STT barrier term drives ``u_i`` to +U
(saturated) whatever the other components do, so

    ydot_i >= U (cos phi - |sin phi|) - w =: v_in          (2-D; |phi| <= phi_max < pi/4).

If every boundary moves *inward* slower than that, ``gamma_L_i'(t) <= v_in`` and
``gamma_U_i'(t) >= -v_in`` for all t, the output at a boundary moves inward relative to it,
so the tube is forward invariant in continuous time with saturated inputs (Nagumo). The
condition is linear in the Bernstein coefficients: each derivative coefficient
``d / t_c (c_{k+1} - c_k)`` of a lower boundary is at most v_in, of an upper boundary at
least -v_in (the derivative lies in their convex hull). It assumes the heading stays within
``phi_max`` of c: run the controller with ``theta_max <= phi_max`` and start the agents
within it (``heading_noise <= phi_max``). Models of order two or more (drones) have no
tube-only condition here: their input also depends on the velocity funnel's state.
"""

from __future__ import annotations

import math

from ..dynamics.spec import DYNAMICS
from ..scenarios import Scenario
from .errors import InfeasibleSpecError

__all__ = ["inward_speed", "CONDITION"]

#: The condition as recorded in the certificate.
CONDITION = (
    "gamma_L_i'(t) <= v_in and gamma_U_i'(t) >= -v_in for all t and i, on the Bernstein derivative "
    "coefficients; v_in = U (cos phi_max - sin phi_max) - w (first-order model, |u_i| <= U, "
    "|w_i| <= w, heading error <= phi_max)"
)


def inward_speed(scenario: Scenario, heading_error: float) -> dict:
    """The certificate entry for ``scenario``: {condition, v_in (m/s), action_bound U (m/s),
    disturbance w (m/s), heading_error phi_max (rad)}.

    ``ValueError`` for a model of order >= 2; ``InfeasibleSpecError`` when v_in <= 0 (the
    disturbance or the heading error leaves the inputs no margin).
    """
    spec = DYNAMICS[scenario.dynamics]
    if spec.order != 1:
        raise ValueError(
            f"input_bound needs a first-order model; {scenario.dynamics!r} has order {spec.order} "
            "(its input depends on the velocity funnel, not on the tube alone)"
        )
    if not (isinstance(heading_error, (int, float)) and 0 <= heading_error < math.pi / 4):
        raise ValueError(f"heading_error must be in [0, pi/4) rad, got {heading_error!r}")
    phi = float(heading_error) if spec.heading else 0.0
    U = float(min(spec.action_high[: scenario.dim]))
    w = float(scenario.disturbance)
    v_in = U * (math.cos(phi) - math.sin(phi)) - w
    if v_in <= 0:
        raise InfeasibleSpecError(
            f"input bound: the inputs of {scenario.dynamics!r} (|u_i| <= {U:g} m/s, heading error "
            f"{phi:.4g} rad) "
            f"cannot beat the disturbance bound {w:g} m/s of scenario {scenario.name!r}: "
            f"v_in = {U:g} (cos {phi:.4g} - sin {phi:.4g}) - {w:g} = {v_in:.4g} m/s <= 0",
            conflicts=["input bound"],
        )
    return {
        "condition": CONDITION,
        "v_in": v_in,
        "action_bound": U,
        "disturbance": w,
        "heading_error": phi,
    }
