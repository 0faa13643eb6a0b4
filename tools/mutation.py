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
Mutation testing of the bridge's safety rules (``make mutation``): mutmut on a copy.

mutmut (3.x) mutates the functions of the modules given (default: the transition
table's module, ``machine.py``) one change at a time and runs the bridge's unit tests
against each; a mutant the tests do not fail survives.  It runs in ``out/mutation``, a
copy of the bridge package and its tests, so the work tree is never changed.  Prints
the score and every survivor; exits 1 when the score is below ``--min-score``.
"""

import argparse
from pathlib import Path
import re
import shutil
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'src' / 'pvtol_bridge'


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('modules', nargs='*', default=['machine.py'],
                        help='modules of pvtol_bridge to mutate (default: machine.py)')
    parser.add_argument('--min-score', type=float, default=95.0,
                        help='the least share of mutants killed [%%] (default 95)')
    parser.add_argument('--out', type=Path, default=ROOT / 'out' / 'mutation',
                        help='the scratch folder (default out/mutation)')
    args = parser.parse_args(argv)
    for name in args.modules:
        if not (PACKAGE / 'pvtol_bridge' / name).is_file():
            parser.error(f'no module pvtol_bridge/{name}')
    shutil.rmtree(args.out, ignore_errors=True)
    shutil.copytree(PACKAGE / 'pvtol_bridge', args.out / 'pvtol_bridge')
    shutil.copytree(PACKAGE / 'test', args.out / 'tests',
                    ignore=shutil.ignore_patterns('__pycache__'))
    sources = ', '.join(f'pvtol_bridge/{m}' for m in args.modules)
    (args.out / 'setup.cfg').write_text(
        '[mutmut]\n'
        f'source_paths = {sources}\n'
        'pytest_add_cli_args_test_selection = tests/\n'
        'pytest_add_cli_args = -p no:cacheprovider -q -p no:randomly\n', encoding='utf-8')
    mutmut = [sys.executable, '-m', 'mutmut']
    run = subprocess.run([*mutmut, 'run'], cwd=args.out, capture_output=True, text=True)
    if run.returncode not in (0, 1):
        print(run.stdout[-3000:], run.stderr[-3000:], sep='\n')
        print(f'mutmut run failed (exit {run.returncode})')
        return 2
    results = subprocess.run([*mutmut, 'results', '--all', 'true'], cwd=args.out,
                             capture_output=True, text=True, check=True).stdout
    status = {}
    for line in results.splitlines():
        found = re.match(r'\s*(\S+): (.+)$', line)
        if found:
            status[found.group(1)] = found.group(2).strip()
    killed = [m for m, s in status.items() if s == 'killed']
    survivors = [(m, s) for m, s in status.items() if s != 'killed']
    score = 100.0 * len(killed) / len(status) if status else 0.0
    print(f'mutation: {sources}: {len(status)} mutants, {len(killed)} killed, '
          f'{len(survivors)} not: score {score:.1f} % (needs {args.min_score:g} %)')
    for mutant, what in survivors:
        print(f'  {what:12s} {mutant}   (see: cd {args.out} && python -m mutmut show {mutant})')
    return 0 if status and score >= args.min_score else 1


if __name__ == '__main__':
    sys.exit(main())
