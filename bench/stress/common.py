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
What every part of ``make stress`` shares: the bounds, the counting and the hostile values.

``Tally`` counts one fuzzed target (commands out, bad ones, violations, escapes, refusals
by reason); ``Hostile`` is the seeded source of hostile values, stamps and parameter
values; ``percentiles``, ``finite``, ``within`` and ``check_values`` are the checks.
"""

from collections import Counter
import math
import random
import re

import numpy as np


G = 9.80665
LINK_TIMEOUT = 0.5            #: [s] the trials' link_timeout (its minimum)
COMMAND_LOSS_BOUND = 0.25     #: [s] command loss -> LAND asked or channels released
HEARTBEAT_LOSS_BOUND = LINK_TIMEOUT + 0.1
REENABLE_BOUND = 0.1          #: [s] re-enable -> the first override: within two ticks
NAN, INF = math.nan, math.inf

#: Values no sensor or controller should send, as float64 (Python API) ...
SPECIAL = (NAN, INF, -INF, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324,
           2.2250738585072014e-308, 0.0, -0.0, 1e-300, 1e300, 3.4e38, -3.4e38, 1e9, -1e9)
#: ... and as float32 (what a MAVLink float field can carry).
SPECIAL32 = (NAN, INF, -INF, 3.4028234e38, -3.4028234e38, 1.4e-45, -1.4e-45, 1.18e-38, 0.0,
             -0.0, 1e30, -1e30, 1e6, -1e6, 100.0, -100.0, 3.2, -3.2)


# ------------------------------------------------------------------ counting


def short(reason):
    """Return a refusal reason without its numbers and values, so reasons can be counted."""
    lines = str(reason).splitlines()
    text = (lines[0] if lines else '').split(' (')[0]
    text = re.sub(r"'[^']*'|\"[^\"]*\"|\[[^\]]*\]|\{[^}]*\}", '…', text)
    text = re.sub(r'got .*', 'got …', text)
    text = re.sub(r'np\.\w+\(([^()]*)\)', r'\1', text)      # np.float32(1.5) is a number too
    text = re.sub(r'(?<![\w.])[-+]?(\d+\.?\d*(e[-+]?\d+)?|nan|inf)(?!\w)', '#', text)
    return text.strip()[:90]


class Tally:
    """Counts of one fuzzed target."""

    def __init__(self, name):
        self.name = name
        self.inputs = 0            #: hostile inputs fed
        self.honest = 0            #: well-formed inputs fed between them (to keep it flying)
        self.commands = 0          #: commands (frames, outputs, samples) out
        self.nonfinite = 0         #: non-finite commands out
        self.out_of_limits = 0     #: commands outside the configured limits
        self.violations = Counter()   #: safety rules broken, by rule
        self.escapes = Counter()      #: exceptions escaping, by call and kind
        self.refusals = Counter()     #: refusals, by reason
        self.examples = {}            #: one input per escape or violation kind

    def refuse(self, reason):
        self.refusals[short(reason)] += 1

    def escape(self, what, error, example=None):
        key = f'{what}: {type(error).__name__}: {short(error)}'
        self.escapes[key] += 1
        self.examples.setdefault(key, repr(example)[:300])

    def violate(self, rule, example=None):
        self.violations[rule] += 1
        self.examples.setdefault(rule, repr(example)[:300])

    def figures(self):
        return {'inputs': self.inputs, 'honest_inputs': self.honest,
                'commands_out': self.commands, 'nonfinite_out': self.nonfinite,
                'out_of_limits': self.out_of_limits,
                'violations': sum(self.violations.values()),
                'escapes': sum(self.escapes.values()),
                'refusals': sum(self.refusals.values()),
                'refusal_reasons': len(self.refusals)}

    def report(self, out):
        f = self.figures()
        out(f'{self.name:<10} {f["inputs"]:>8} {f["commands_out"]:>9} {f["nonfinite_out"]:>9} '
            f'{f["out_of_limits"]:>9} {f["violations"]:>9} {f["escapes"]:>8} '
            f'{f["refusals"]:>9}')
        for kind, counter in (('ESCAPE', self.escapes), ('VIOLATION', self.violations)):
            for key, n in counter.most_common():
                out(f'    {kind} x{n}: {key}  e.g. {self.examples.get(key, "")}')
        for reason, n in self.refusals.most_common(8):
            out(f'    refused x{n}: {reason}')
        if len(self.refusals) > 8:
            rest = sum(n for _, n in self.refusals.most_common()[8:])
            out(f'    refused x{rest}: ({len(self.refusals) - 8} other reasons)')


def percentiles(values):
    """Return (p50, p99, max) of ``values`` (nearest rank), or NaNs if empty."""
    if not values:
        return NAN, NAN, NAN
    s = sorted(values)

    def rank(p):
        return s[max(0, math.ceil(p / 100.0 * len(s)) - 1)]
    return rank(50), rank(99), s[-1]


def finite(*values):
    try:
        return all(math.isfinite(v) for v in values)
    except TypeError:
        return False


# ----------------------------------------------------------- hostile values


class Hostile:
    """Seeded generators of hostile values, times and parameter values."""

    def __init__(self, seed):
        self.rng = random.Random(seed)

    def value(self, normal, p=0.3):
        """
        Return a float-like sample value: ``normal`` mostly, else a special or odd type.

        The odd types include numpy scalars (what a Python caller may pass; a ROS message
        field is always a Python float).
        """
        rng = self.rng
        r = rng.random()
        if r > p:
            return normal
        r /= p
        if r < 0.75:
            return rng.choice(SPECIAL)
        return rng.choice((int(normal), True, False, 10**6, -(10**6), np.float32(normal),
                           np.float64(normal), np.float32(np.inf), np.float64(np.nan)))

    def f32(self, normal, p=0.4):
        return normal if self.rng.random() > p else self.rng.choice(SPECIAL32)

    def uint(self, bits, normal, p=0.4):
        rng = self.rng
        if rng.random() > p:
            return normal
        return rng.choice((0, 2**bits - 1, rng.randrange(2**bits), 2**(bits - 1)))

    def stamp(self, now, p=0.3):
        """Return a sample stamp: ``now`` less a small delay mostly, else stale, future, odd."""
        rng = self.rng
        if rng.random() > p:
            return now - rng.uniform(0.0, 0.02)
        return rng.choice((now, now - rng.uniform(0.2, 100.0), now + rng.uniform(0.05, 5.0),
                           now + 1e9, now - 1e9, NAN, INF, -INF, 0.0, -0.0, 5e-324, 1e308,
                           -1e308, now - 0.25, now + 0.05, now + 0.0500001))

    def param(self, spec):
        """Return a hostile value for ``spec``: valid, off range, odd or of another type."""
        rng = self.rng
        r = rng.random()
        low = spec.low if spec.low is not None else -1e6
        high = spec.high if spec.high is not None else 1e6
        kind = spec.kind
        if r < 0.35:                          # a valid value of the right type
            if kind == 'bool':
                return rng.random() < 0.5
            if kind == 'str':
                return rng.choice(spec.choices) if spec.choices else spec.default
            if kind == 'int':
                return rng.randint(int(math.ceil(low)), int(math.floor(high)))
            return rng.choice((low, high, rng.uniform(low, high), spec.default))
        if r < 0.55 and kind in ('int', 'float'):    # just outside, or special
            off = rng.choice((low - 1, high + 1, low - abs(low) * 1e-9 - 1e-12,
                              high + abs(high) * 1e-9 + 1e-12, -low, -high))
            if kind == 'int':
                return rng.choice((int(off), 10**400, -(10**400), 2**63, -2**63 - 1))
            return rng.choice((off, NAN, INF, -INF, 1e308, -1e308, 5e-324, -0.0,
                               np.float64(off), np.float32(high)))
        return rng.choice((None, '', 'nan', '1.0', 'land; rm -rf /', '\x00\xff', b'bytes',
                           [], [1.0, 2.0], {}, {'a': 1}, (1,), True, False, 0, 1, -1, 1.0,
                           10**400, NAN, INF, object(), 1j, set(), '9' * 5000))

    def changes(self, specs, unknown=0.05):
        """Return a dict of one to three hostile parameter values (some of unknown names)."""
        rng = self.rng
        out = {}
        for _ in range(rng.randint(1, 3)):
            if rng.random() < unknown:
                out[rng.choice(('nope', '', 'A1', 'a1 ', '__class__', 'x' * 300))] = 1.0
            else:
                spec = rng.choice(specs)
                out[spec.name] = self.param(spec)
        return out


def within(spec, value):
    """Whether a value that validation let through is of the spec's type and in range."""
    kind = spec.kind
    if kind == 'bool':
        return isinstance(value, bool)
    if kind == 'str':
        return isinstance(value, str) and (not spec.choices or value in spec.choices)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if kind == 'float' and (not isinstance(value, float) or not math.isfinite(value)):
        return False
    if kind == 'int' and not isinstance(value, int):
        return False
    return ((spec.low is None or value >= spec.low)
            and (spec.high is None or value <= spec.high))


def check_values(tally, specs, values, where):
    by_name = {s.name: s for s in specs}
    for name, value in values.items():
        spec = by_name.get(name)
        if spec is None or not within(spec, value):
            tally.out_of_limits += 1
            tally.violate(f'{where}: accepted {name} outside its spec', value)
