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
The two-state Kalman filter the hover and wind estimates share: [velocity, parameter].

Both track a velocity v whose rate depends linearly on a slowly varying parameter p,
and measure v: the hover estimate v = vz, p = 1 / hover (``hover``), the wind estimate
v the velocity along an axis, p the force the wind adds (``wind``).  Over a step

    v+ = a v + f p + u,    p+ = p,

with process noise q0 on v and q1 on p (a random walk), corrected with each measured v
of variance r.  An innovation beyond ``gate`` sigma (an estimator reset, a bump) takes
the measurement for v and teaches p nothing; ``learn`` False keeps p too (frozen).
Pure: lists in, lists out.
"""


def predict(x, p, a, f, u, q0, q1):
    """Return (x, P) one step on: x+ = [a x0 + f x1 + u, x1], P+ = F P F^T + diag(q0, q1)."""
    (p00, p01), (p10, p11) = p
    n00 = a * a * p00 + a * f * (p10 + p01) + f * f * p11 + q0
    n01 = a * p01 + f * p11
    return [a * x[0] + f * x[1] + u, x[1]], [[n00, n01], [n01, p11 + q1]]


def correct(x, p, measured, r, gate, learn):
    """Return (x, P, outlier) after a measured velocity of variance ``r``."""
    (p00, p01), (_, p11) = p
    s = p00 + r
    innovation = measured - x[0]
    if innovation * innovation > gate * gate * s:
        return [measured, x[1]], [[r, 0.0], [0.0, p11]], True
    k0 = p00 / s
    k1 = p01 / s if learn else 0.0
    x = [x[0] + k0 * innovation, x[1] + k1 * innovation]
    if learn:
        return x, [[(1.0 - k0) * p00, (1.0 - k0) * p01],
                   [(1.0 - k0) * p01, p11 - k1 * p01]], False
    return x, [[(1.0 - k0) * p00, 0.0], [0.0, p11]], False
