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
Fuzz the sim's ``SimStepper``: command, tick and reconfigure with hostile values.

Every sample out is checked: finite, and stamped in order and not ahead of sim time.
"""

from pvtol_sim.params import SIM_PARAMS
from pvtol_sim.plant import SimConfig
from pvtol_sim.stepper import SimStepper

from .common import finite, Hostile, INF, Tally


def fuzz_stepper(n, seed):
    """Feed ``n`` hostile inputs to a SimStepper; return the Tally."""
    tally = Tally('stepper')
    h = Hostile(seed)
    rng = h.rng
    specs = SIM_PARAMS
    stepper = SimStepper(SimConfig())
    last = [-INF, -INF]
    while tally.inputs < n:
        r = rng.random()
        hostile = rng.random() < 0.6
        what = 'command' if r < 0.45 else 'tick' if r < 0.97 else 'reconfigure'
        try:
            if what == 'command':
                u1 = h.value(1.0 + rng.gauss(0, 0.1), 0.8) if hostile else 1.0
                u2 = h.value(rng.gauss(0, 0.2), 0.8) if hostile else 0.0
                try:
                    stepper.command(u1, u2)
                except ValueError as error:
                    tally.refuse(error)
            elif what == 'tick':
                out = stepper.tick()
                for i, samples in enumerate((out.poses, out.imus)):
                    for sample in samples:
                        tally.commands += 1
                        if not finite(*sample):
                            tally.nonfinite += 1
                            tally.violate('non-finite sample out', sample)
                        if sample[0] < last[i] or sample[0] > out.t + 1e-9:
                            tally.out_of_limits += 1
                            tally.violate('sample stamped out of order or ahead of sim time',
                                          (sample[0], last[i], out.t))
                        last[i] = sample[0]
                if not finite(*out.truth):
                    tally.nonfinite += 1
                    tally.violate('non-finite true state', out.truth)
            else:
                ok, why = stepper.reconfigure(h.changes(specs, 0.1))
                if not ok:
                    tally.refuse(why)
        except Exception as error:  # noqa: B902  (an escape is what is counted)
            tally.escape(what, error, stepper.plant.state)
            stepper = SimStepper(SimConfig())
            last = [-INF, -INF]
        if hostile or what != 'command':
            tally.inputs += 1
        else:
            tally.honest += 1
    return tally
