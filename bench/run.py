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
``make bench``: every bench/bench_*.py module's ``run()``, then one JSON line.

Each module's ``run()`` prints its own lines (a measurement next to its baseline and
their ratio, measured in the same run) and returns a dict of numbers; the last line
printed here is one JSON object merging them all.
"""

import importlib.util
import json
from pathlib import Path
import sys


def main():
    here = Path(__file__).resolve().parent
    merged = {}
    for path in sorted(here.glob('bench_*.py')):
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        print(f'== {path.stem}', flush=True)
        merged.update(module.run())
    print(json.dumps(merged, sort_keys=True))
    return 0


if __name__ == '__main__':
    sys.exit(main())
