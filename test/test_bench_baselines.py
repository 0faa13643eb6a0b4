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

"""The benchmarks' baselines compute what they stand in for, so the ratios mean something."""

import importlib.util
from pathlib import Path

from pvtol_control.nodes.configfiles import find_config
from pvtol_sim.runner import Scenario

BENCH = Path(__file__).resolve().parents[1] / 'bench' / 'bench_core.py'


def load():
    spec = importlib.util.spec_from_file_location('bench_core', BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_naive_controller_and_plant_match_the_real_ones():
    bench = load()
    scenario = Scenario.from_file(find_config())
    fast, slow = bench.bench_control_step(scenario, n=200)   # asserts agreement to 1e-12
    assert fast > 0.0 and slow > 0.0
    rtf, base_rtf, error = bench.bench_runner(scenario, duration=2.0)   # asserts < 1e-9 m
    assert error < 1e-6
