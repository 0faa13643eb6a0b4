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
The figures a flight through the bridge is judged by (the real-autopilot acceptance).

One place for the arithmetic that the closed-loop tests against the vehicle simulator,
the ArduCopter SITL test and ``python -m pvtol_sim --backend mavlink`` all print:

- ``z_error``: mean |z - z_d| over the ``window`` seconds before the first setpoint
  step (or the end), and ``max_z`` over the whole flight;
- ``drift_x``, ``drift_y``: the largest horizontal distance from the take-off point
  along and across the plane, from ``settled`` seconds on until the first step;
- ``max_pitch_deg``: the largest |pitch| of the whole flight, the autopilot's own
  (``attitude_pitch``: the pitch the controller sees has the wind's lean taken off);
- ``pitch_pwm_std``: the standard deviation of the pitch channel's PWM over the same
  window as ``z_error`` (a limit cycle shows here); absent when no PWM was sent (the
  attitude-target interface);
- after a step to x_s at t_s: ``step_error`` = |x - x_s| at t_s + ``step_time`` and
  ``step_max_error``, the largest |x - x_s| from then on.

Rows are the columns of ``mavlink_runner.MAVLINK_COLUMNS``.  Pure: numbers in and out.
"""

import math
import statistics


def flight_figures(rows, setpoint, steps=(), window=15.0, settled=20.0, step_time=30.0):
    """Return the figures of a flight (a dict); ``steps`` as (t, x, z) setpoint changes."""
    t = rows['t']
    if not t:
        raise ValueError('no rows')
    first_step = min((s[0] for s in steps), default=t[-1])
    x0, y0 = rows['x'][0], rows['y'][0]
    zd = setpoint[1]
    before = [i for i, ti in enumerate(t) if first_step - window <= ti <= first_step]
    hold = [i for i, ti in enumerate(t) if settled <= ti <= first_step]
    pwm = [rows['pitch_pwm'][i] for i in before if math.isfinite(rows['pitch_pwm'][i])]
    out = {
        'z_error': statistics.fmean(abs(rows['z'][i] - zd) for i in before) if before
        else math.nan,
        'max_z': max(rows['z']),
        'drift_x': max((abs(rows['x'][i] - x0) for i in hold), default=math.nan),
        'drift_y': max((abs(rows['y'][i] - y0) for i in hold), default=math.nan),
        'max_pitch_deg': math.degrees(max(abs(p) for p in _attitude_pitch(rows))),
        'hover_estimate': rows['hover'][before[-1]] if before else math.nan,
    }
    if pwm or not hold:
        out['pitch_pwm_std'] = statistics.pstdev(pwm) if len(pwm) > 1 else math.nan
    if steps:
        ts, xs, _ = min(steps)
        after = [i for i, ti in enumerate(t) if ti >= ts + step_time]
        out['step_error'] = abs(rows['x'][after[0]] - xs) if after else math.nan
        out['step_max_error'] = max((abs(rows['x'][i] - xs) for i in after), default=math.nan)
    return out


def _attitude_pitch(rows):
    """Return the autopilot's pitch where the rows have it, else the plane's pitch."""
    pitch = [p for p in rows.get('attitude_pitch', ()) if math.isfinite(p)]
    return pitch or rows['pitch']


#: The acceptance bounds of the real-autopilot issue, by figure.
BOUNDS = {'z_error': 0.1, 'max_z': 3.0, 'drift_x': 1.0, 'drift_y': 1.0, 'max_pitch_deg': 10.0,
          'pitch_pwm_std': 15.0, 'step_error': 0.1, 'step_max_error': 0.1}


def failures(figures, bounds=None):
    """Return the figures beyond their bounds, as readable strings (empty: all met)."""
    out = []
    for name, bound in (bounds or BOUNDS).items():
        if name in figures and not figures[name] <= bound:
            out.append(f'{name} {figures[name]:.3f} > {bound:g}')
    return out


#: The acceptance bounds of flying in wind (issue 16), by figure.
WIND_BOUNDS = {'x_error': 0.1, 'drift_y': 0.3, 'z_error': 0.1, 'max_pitch_deg': 15.0,
               'step_error': 0.1, 'wind_error': 0.5}
#: Flying indoors on a tracker, judged in the simulator's truth (issue 26): ArduCopter SITL,
#: and PX4 SIH (EKF2 on external vision only).
INDOOR_BOUNDS = {'x_error': 0.03, 'z_error': 0.03, 'drift_y': 0.1, 'step_error': 0.05}
PX4_INDOOR_BOUNDS = {'x_error': 0.1, 'z_error': 0.1, 'step_error': 0.1}
TURBULENCE_BOUNDS = {'x_error': 0.25, 'x_max': 1.0, 'z_error': 0.15}
GUST_BOUNDS = {'gust_max': 1.5, 'gust_back': 20.0}


def wind_figures(rows, setpoint, steps=(), wind=None, gust_time=None, window=15.0,
                 settled=20.0):
    """
    Return the figures of a flight in wind: those of ``flight_figures`` and more.

    - ``x_error``: mean |x - x_d| over the ``window`` s before the first step, and
      ``x_max``, the largest |x - x_d| from ``settled`` s until then;
    - ``wind_error``: at the end of that window, |shown wind speed - ``wind``| [m/s]
      (the bridge's estimate along and across, as /diagnostics shows it);
    - after a gust at ``gust_time``: ``gust_max``, the largest |x - x_d| from then
      until the first step, and ``gust_back``, how long after the gust x stays within
      0.3 m of x_d for good (inf if never).
    """
    out = flight_figures(rows, setpoint, steps, window, settled)
    t = rows['t']
    first_step = min((s[0] for s in steps), default=t[-1])
    xd = setpoint[0]
    before = [i for i, ti in enumerate(t) if first_step - window <= ti <= first_step]
    hold = [i for i, ti in enumerate(t) if settled <= ti <= first_step]
    out['x_error'] = statistics.fmean(abs(rows['x'][i] - xd) for i in before) if before \
        else math.nan
    out['x_max'] = max((abs(rows['x'][i] - xd) for i in hold), default=math.nan)
    if wind is not None and before:
        i = before[-1]
        shown = math.hypot(rows['wind_along'][i], rows['wind_across'][i])
        out['wind_error'] = abs(shown - wind)
    if gust_time is not None:
        after = [i for i, ti in enumerate(t) if gust_time <= ti <= first_step]
        out['gust_max'] = max((abs(rows['x'][i] - xd) for i in after), default=math.nan)
        back = math.inf
        for i in reversed(after):
            if abs(rows['x'][i] - xd) > 0.3:
                break
            back = t[i] - gust_time
        out['gust_back'] = back
    return out
