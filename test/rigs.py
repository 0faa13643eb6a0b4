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
What the firmware tests share: the private namespace their firmware needs, the CSV.

Reading the runner's CSV of a flight is ``read_rows``.

ArduCopter SITL and PX4 SITL bind their ports on every interface, so ``test_sitl`` and
``test_px4_sitl`` start them only inside a private network namespace (``unshare -n``);
where none can be made they skip, saying why.  Imported by path (the tests run with
``--import-mode=importlib``: each puts this folder on ``sys.path`` first).
"""

import csv
import shutil
import subprocess


def read_rows(path):
    """Return the columns of the runner's CSV at ``path``: name -> list of floats."""
    with open(path, newline='') as stream:
        reader = csv.DictReader(stream)
        rows = {name: [] for name in reader.fieldnames}
        for row in reader:
            for name, value in row.items():
                rows[name].append(float(value))
    return rows


def namespace_refusal(firmware):
    """Return why ``firmware`` cannot be given a private network namespace here, or ''."""
    if shutil.which('unshare') is None or shutil.which('ip') is None:
        return 'unshare and ip (util-linux, iproute2) are needed for a private namespace'
    probe = subprocess.run(['unshare', '-n', 'true'], capture_output=True)
    if probe.returncode != 0:
        return ('cannot make a private network namespace here (unshare -n: '
                f'{probe.stderr.decode().strip() or probe.returncode}); {firmware} binds '
                'every interface, so it is not started outside one')
    return ''
