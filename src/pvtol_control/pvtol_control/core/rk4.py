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
One RK4 step of model (2), for floats and numpy arrays alike.

Model (2):   x'' = -sin(theta) u1 + eps cos(theta) u2
             y'' =  cos(theta) u1 + eps sin(theta) u2 - 1
             theta'' = u2

``rk4_step`` is the one hand-written RK4 of (2): the embedded plant
(``pvtol_sim.plant.Plant``) steps a tuple of floats with it, and the batch simulator's
``'direct'`` integrator (``pvtol_sim.batch``) steps a (6, N) array, one
trajectory per column, with the same operations in the same order.  Only the sine and
cosine are passed in: ``math.sin``/``math.cos`` (the default, fastest on floats) or
``np.sin``/``np.cos`` (over arrays); every other operation is plain arithmetic, which
broadcasts.
"""

import math


def rk4_step(state, u1, u2, eps, h, dx=0.0, dy=0.0, sin=math.sin, cos=math.cos):
    """
    One RK4 step of model (2) with the inputs and disturbance held over the step.

    ``state`` is (x, x', y, y', theta, theta') in the paper's variables, floats or arrays
    (any unpacking of six: a tuple, or a (6, N) array); u1, u2, eps, dx and dy are floats
    or arrays that broadcast with them; (dx, dy) is a disturbance acceleration added to
    x'' and y''.  ``sin`` and ``cos``: ``math``'s for floats, ``np``'s for arrays.
    Returns the new state as a tuple of six.

    Written out by hand: theta'' = u2 is constant over the step, so the stage angles
    are known in closed form, and each stage costs one sine and one cosine.
    """
    x, vx, y, vy, th, w = state
    h2 = 0.5 * h
    eu2 = eps * u2
    g1 = dy - 1.0
    # stage 1
    s = sin(th)
    c = cos(th)
    ax1 = -s * u1 + eu2 * c + dx
    ay1 = c * u1 + eu2 * s + g1
    # stage 2 (and 3: same angular velocity)
    w2 = w + h2 * u2
    th2 = th + h2 * w
    s = sin(th2)
    c = cos(th2)
    ax2 = -s * u1 + eu2 * c + dx
    ay2 = c * u1 + eu2 * s + g1
    vx2 = vx + h2 * ax1
    vy2 = vy + h2 * ay1
    th3 = th + h2 * w2
    s = sin(th3)
    c = cos(th3)
    ax3 = -s * u1 + eu2 * c + dx
    ay3 = c * u1 + eu2 * s + g1
    vx3 = vx + h2 * ax2
    vy3 = vy + h2 * ay2
    # stage 4
    w4 = w + h * u2
    th4 = th + h * w2
    s = sin(th4)
    c = cos(th4)
    ax4 = -s * u1 + eu2 * c + dx
    ay4 = c * u1 + eu2 * s + g1
    vx4 = vx + h * ax3
    vy4 = vy + h * ay3
    h6 = h / 6.0
    return (x + h6 * (vx + 2.0 * (vx2 + vx3) + vx4),
            vx + h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4),
            y + h6 * (vy + 2.0 * (vy2 + vy3) + vy4),
            vy + h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4),
            th + h6 * (w + 4.0 * w2 + w4),
            w4)
