# Copyright 2026 The PVTOL node suite authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The PVTOL model: (2) in the paper's normalized variables, (1) in physical ones.

Model (2):   x'' = -sin(theta) u1 + eps cos(theta) u2
             y'' =  cos(theta) u1 + eps sin(theta) u2 - 1
             theta'' = u2

Model (1), with thrust u1_bar [N], rolling moment u2_bar [N m], mass m, inertia J:

             m x_bar'' = -u1_bar sin(theta) + eps0 u2_bar cos(theta)
             m y_bar'' =  u1_bar cos(theta) + eps0 u2_bar sin(theta) - m g
             J theta'' =  u2_bar

The paper prints the second line of (1) with -u1_bar cos(theta); that cannot be, since
the thrust must hold the aircraft up against m g, and dividing it by m g would not give
(2).  We use the sign that does.  The normalization of Section 2 is x = x_bar / g,
y = y_bar / g, u1 = u1_bar / (m g), u2 = u2_bar / J and eps = eps0 J / (m g).

States are tuples (x, x', y, y', theta, theta').  ``Plant`` integrates (2) with a
fixed-step RK4, ``rk4_step``: the one of ``pvtol_control.core.rk4``, which the batch
simulator runs over arrays too; the external disturbance is an acceleration in the
paper's variables.
"""

from dataclasses import dataclass
import math

from pvtol_control.core.rk4 import rk4_step

__all__ = ['PhysicalParams', 'ground_contact', 'paper_rhs', 'physical_rhs', 'rk4_generic',
           'rk4_step']

_sin = math.sin
_cos = math.cos


def paper_rhs(state, u1, u2, eps, dx=0.0, dy=0.0):
    """Right-hand side of model (2), plus a disturbance acceleration (dx, dy)."""
    _, vx, _, vy, th, w = state
    s = _sin(th)
    c = _cos(th)
    return (vx, -s * u1 + eps * c * u2 + dx, vy, c * u1 + eps * s * u2 - 1.0 + dy, w, u2)


@dataclass(frozen=True)
class PhysicalParams:
    """The physical constants of model (1)."""

    mass: float = 1.0       #: m [kg]
    inertia: float = 0.01   #: J [kg m^2]
    eps0: float = 0.0       #: coupling of the rolling moment into the forces [1/m]
    g: float = 9.80665      #: gravity [m/s^2]

    @property
    def epsilon(self):
        """Return the normalized coupling eps = eps0 J / (m g) of (2)."""
        return self.eps0 * self.inertia / (self.mass * self.g)

    def normalize_inputs(self, u1_bar, u2_bar):
        """(u1, u2) of (2) from thrust [N] and rolling moment [N m]."""
        return u1_bar / (self.mass * self.g), u2_bar / self.inertia

    def normalize_state(self, state_bar):
        """State of (2) from a state of (1) (positions and velocities divided by g)."""
        xb, vxb, yb, vyb, th, w = state_bar
        g = self.g
        return (xb / g, vxb / g, yb / g, vyb / g, th, w)


def physical_rhs(state_bar, u1_bar, u2_bar, params):
    """Right-hand side of model (1), with the sign of the thrust fixed (see above)."""
    _, vxb, _, vyb, th, w = state_bar
    m = params.mass
    s = _sin(th)
    c = _cos(th)
    return (vxb, (-u1_bar * s + params.eps0 * u2_bar * c) / m,
            vyb, (u1_bar * c + params.eps0 * u2_bar * s) / m - params.g,
            w, u2_bar / params.inertia)


def rk4_generic(rhs, state, h, *args):
    """Take a plain RK4 step of any right-hand side (used to cross-check ``rk4_step``)."""
    k1 = rhs(state, *args)
    k2 = rhs(tuple(s + 0.5 * h * k for s, k in zip(state, k1)), *args)
    k3 = rhs(tuple(s + 0.5 * h * k for s, k in zip(state, k2)), *args)
    k4 = rhs(tuple(s + h * k for s, k in zip(state, k3)), *args)
    return tuple(s + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                 for s, a, b, c, d in zip(state, k1, k2, k3, k4))


def ground_contact(state):
    """
    Inelastic contact with the ground y = 0: no sinking, no sliding while down.

    Applied after each step: a vehicle at or below the ground that is moving down is
    put on the ground with zero linear velocity.  Attitude is left to the dynamics.
    """
    x, vx, y, vy, th, w = state
    if y <= 0.0 and vy <= 0.0:
        return (x, 0.0, 0.0, 0.0, th, w)
    return state
