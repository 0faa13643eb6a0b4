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
The README and docs/*.md against the repository: their commands and links must hold.

The shell commands are read from the fenced ``sh`` blocks (continuation lines joined,
comments dropped, ``sh -c '...'`` scripts read too) and checked without running them,
so that commands which need ROS 2 or SITL are checked as well:

- ``make TARGET``: the target is in the Makefile;
- ``python -m MODULE ARGS``: the module imports, ``MODULE --help`` exits 0 (for a
  subcommand, ``MODULE SUB --help``), and every ``--flag`` the command passes is in it;
- ``ros2 run PKG EXE``: a console script of that package; ``ros2 launch PKG FILE k:=v``:
  the launch file exists and declares each argument; ``ros2 param ... /NS/NODE NAME``:
  the node's parameter table has NAME; ``ros2 service call`` and ``ros2 topic``: a
  service or topic some node creates, under the launch file's default namespace, and a
  message type the sources import;
- every path into the repository (config/..., bench/..., test/..., src/..., docs/...,
  a name in config/ given to ``--config`` or ``--mavlink-params``, an installed config or
  launch file) exists.

Besides: every relative link (and its #anchor) between the pages resolves inside the
repository, every fenced block says its language (so no command hides in an untagged
one), every docs page has a title and a first paragraph and is linked from the README,
and the README's two commands are on its first screen.
"""

from dataclasses import dataclass
import functools
import importlib.util
import os
from pathlib import Path
import re
import shlex
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'
PAGES = [README, *sorted((ROOT / 'docs').glob('*.md'))]
SHELL = {'sh', 'bash', 'shell', 'console'}
REPO_DIRS = {'config', 'bench', 'test', 'src', 'docs'}
CONFIG_NAME_FLAGS = {'--config', '--mavlink-params'}
URL_FLAGS = {'--mavlink-url', '--url', 'vehicle_url'}
FIRST_SCREEN = 40

FENCE = re.compile(r'^ {0,3}(`{3,}|~{3,})\s*([^\s`]*)')
ASSIGNMENT = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*=')
PYTHON = re.compile(r'^python(3(\.\d+)?)?$')
LINK = re.compile(r'!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
SCHEME = re.compile(r'^[a-z][a-z0-9+.-]*:', re.I)
PLACEHOLDER = re.compile(r'^(\[.*|.*\]|<[\w .-]+>|\.\.\.)$')


@dataclass(frozen=True)
class Block:
    """One fenced code block of a page."""

    page: Path
    line: int
    end: int
    lang: str
    text: str


@dataclass(frozen=True)
class Command:
    """One simple command of a fenced shell block, its words as the shell splits them."""

    page: Path
    line: int
    words: tuple

    def where(self):
        return f'{self.page.relative_to(ROOT)}:{self.line}: {shlex.join(self.words)}'


def blocks(page):
    """Each fenced code block of ``page``, with the lines of its two fences."""
    found, lines = [], page.read_text(encoding='utf-8').splitlines()
    i = 0
    while i < len(lines):
        opening = FENCE.match(lines[i])
        if not opening:
            i += 1
            continue
        fence, start, body = opening.group(1), i + 1, []
        i += 1
        while i < len(lines) and not (lines[i].lstrip().startswith(fence)
                                      and not lines[i].strip().strip(fence[0])):
            body.append(lines[i])
            i += 1
        found.append(Block(page, start, i + 1, opening.group(2).lower(),
                           '\n'.join(body) + '\n'))
        i += 1
    return found


def strip_comments(text):
    """``text`` without its shell comments (an unquoted # that starts a word)."""
    out, quote, i = [], None, 0
    while i < len(text):
        char = text[i]
        if quote == "'":
            quote = None if char == "'" else quote
        elif char == '\\' and i + 1 < len(text):
            out.append(text[i:i + 2])
            i += 2
            continue
        elif quote == '"':
            quote = None if char == '"' else quote
        elif char in '\'"':
            quote = char
        elif char == '#' and (i == 0 or text[i - 1] in ' \t\n;&|('):
            end = text.find('\n', i)
            i = len(text) if end < 0 else end
            continue
        out.append(char)
        i += 1
    return ''.join(out)


def split_commands(text):
    """Split a shell script into its simple commands, each a list of words."""
    lexer = shlex.shlex(strip_comments(text).replace('\\\n', ' '), posix=True,
                        punctuation_chars=';&|()<>\n')
    lexer.whitespace = ' \t\r'
    lexer.whitespace_split = True
    lexer.commenters = ''
    commands, words = [], []
    for token in lexer:
        if token and not token.strip(';&|()<>\n'):
            if words:
                commands.append(words)
            words = []
        else:
            words.append(token)
    if words:
        commands.append(words)
    return commands


def unwrap(words):
    """Return the command a wrapper runs: drop VAR=value, env, exec, unshare, their options."""
    words = list(words)
    while words:
        if ASSIGNMENT.match(words[0]) or words[0] in ('exec', 'time'):
            words.pop(0)
        elif words[0] in ('env', 'unshare'):
            words.pop(0)
            while words and (words[0].startswith('-') or ASSIGNMENT.match(words[0])):
                if words.pop(0) == '-u' and words:
                    words.pop(0)
        else:
            break
    return words


def commands_of(page):
    """Every command of the page's shell blocks, ``sh -c`` scripts included."""
    found = []

    def add(block, script):
        for words in split_commands(script):
            found.append(Command(page, block.line, tuple(words)))
            inner = unwrap(words)
            if inner[:1] in (['sh'], ['bash']) and '-c' in inner:
                at = inner.index('-c') + 1
                if at < len(inner):
                    add(block, inner[at])

    for block in blocks(page):
        if block.lang in SHELL:
            add(block, block.text)
    return found


COMMANDS = [command for page in PAGES for command in commands_of(page)]


# What the repository holds, read from its sources.

@functools.lru_cache(maxsize=None)
def make_targets():
    text = (ROOT / 'Makefile').read_text(encoding='utf-8')
    return set(re.findall(r'^([A-Za-z0-9_.-]+)\s*:(?!=)', text, re.M))


@functools.lru_cache(maxsize=None)
def console_scripts(package):
    setup = ROOT / 'src' / package / 'setup.py'
    return set(re.findall(r"'([\w.-]+)\s*=\s*[\w.]+:\w+'", setup.read_text(encoding='utf-8')))


def _sources():
    return sorted((ROOT / 'src').glob('*/*/**/*.py'))


@functools.lru_cache(maxsize=None)
def source_text():
    return '\n'.join(p.read_text(encoding='utf-8') for p in _sources())


@functools.lru_cache(maxsize=None)
def topics():
    """Topic names the nodes create (relative, ~/private or /absolute)."""
    made = re.findall(
        r"(?:publisher|create_subscription|TickInput)\(\s*(?:self,\s*)?\w+,\s*'([^']+)'",
        source_text())
    return set(made)


@functools.lru_cache(maxsize=None)
def services():
    return set(re.findall(r"create_service\(\s*\w+,\s*'([^']+)'", source_text()))


@functools.lru_cache(maxsize=None)
def namespace():
    launch = (ROOT / 'src/pvtol_control/launch/pvtol.launch.py').read_text(encoding='utf-8')
    found = re.search(r"DeclareLaunchArgument\(\s*'namespace',\s*default_value='([^']*)'",
                      launch)
    return found.group(1) if found else ''


@functools.lru_cache(maxsize=None)
def node_parameters():
    """Each node's name and the names of its parameters, from the parameter tables."""
    from pvtol_bridge.params import BRIDGE_PARAMS, NODE_NAME as BRIDGE
    from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME as CONTROLLER
    from pvtol_sim.params import NODE_NAME as SIM_NODE_NAME, SIM_PARAMS
    return {name: {spec.name for spec in specs}
            for name, specs in ((CONTROLLER, CONTROLLER_PARAMS), (SIM_NODE_NAME, SIM_PARAMS),
                                (BRIDGE, BRIDGE_PARAMS))}


@functools.lru_cache(maxsize=None)
def help_text(*what):
    """Return what ``python WHAT --help`` prints (WHAT: ``-m module [sub]`` or a script)."""
    env = dict(os.environ, MPLBACKEND='Agg')
    done = subprocess.run([sys.executable, *what, '--help'], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    return done.stdout if done.returncode == 0 else None


def mentions(text, flag):
    return re.search(r'(?<![\w-])' + re.escape(flag) + r'(?![\w-])', text) is not None


# The checks, one per kind of command.

def check_make(words):
    targets = [w for w in words[1:] if not w.startswith('-') and not ASSIGNMENT.match(w)]
    return [f'make {t}: no such target in the Makefile' for t in targets
            if t not in make_targets()]


def check_python(words):
    if '-m' not in words[1:-1]:
        return _check_script(words)
    at = words.index('-m')
    module, args = words[at + 1], words[at + 2:]
    try:
        found = importlib.util.find_spec(module)
    except ImportError as error:
        return [f'python -m {module}: {error}']
    if found is None:
        return [f'python -m {module}: no such module']
    usage = help_text('-m', module)
    if usage is None:
        return [f'python -m {module} --help does not exit 0']
    choices = re.search(r'\{([\w,.-]+)\}', usage)
    if args and choices and args[0] in choices.group(1).split(','):
        usage = help_text('-m', module, args[0])
        if usage is None:
            return [f'python -m {module} {args[0]} --help does not exit 0']
    return _check_flags(f'python -m {module}', args, usage) + _check_urls(args)


def _check_script(words):
    """``python script.py --flags``: a script of the repository, its --help has the flags."""
    script, args = (words[1], words[2:]) if len(words) > 1 else ('', [])
    if not script.endswith('.py') or not (ROOT / script).is_file() or not _flags(args):
        return []
    usage = help_text(script)
    if usage is None:
        return [f'python {script} --help does not exit 0']
    return _check_flags(f'python {script}', args, usage)


def _flags(args):
    return {a.split('=', 1)[0] for a in args
            if a.startswith('-') and not re.match(r'^-\.?\d', a) and a not in ('-', '--')}


def _check_flags(what, args, usage):
    return [f'{what}: {flag} is not in its --help' for flag in sorted(_flags(args))
            if not mentions(usage, flag)]


def _check_urls(args):
    """Each MAVLink URL the command passes is one the bridge's link accepts."""
    from pvtol_bridge.link import check_url, LinkError
    problems = []
    for flag, value in zip(args, args[1:]):
        if flag in URL_FLAGS:
            try:
                check_url(value)
            except LinkError as error:
                problems.append(f'{flag} {value}: the bridge refuses it ({error})')
    return problems


def check_ros2(words):
    if len(words) < 3:
        return []
    verb, rest = words[1], words[2:]
    if verb == 'run':
        return _check_ros2_run(rest)
    if verb == 'launch':
        return _check_ros2_launch(rest)
    if verb == 'param' and len(rest) >= 3 and rest[0] in ('set', 'get', 'describe'):
        return _check_ros2_param(rest[1], rest[2])
    if verb == 'service' and len(rest) >= 3 and rest[0] == 'call':
        return _check_name('service', rest[1], services()) + _check_type(rest[2])
    if verb == 'topic' and len(rest) >= 2 and rest[0] in ('echo', 'hz', 'pub', 'info', 'bw'):
        names = [w for w in rest[1:] if not w.startswith('-')]
        problems = _check_name('topic', names[0], topics()) if names else []
        if rest[0] == 'pub' and len(names) >= 2:
            problems += _check_type(names[1])
        return problems
    return []


def _check_ros2_run(rest):
    package, executable = rest[0], rest[1] if len(rest) > 1 else ''
    if not (ROOT / 'src' / package).is_dir():
        return []
    if executable not in console_scripts(package):
        return [f'ros2 run {package} {executable}: no such console script in '
                f'src/{package}/setup.py']
    return []


def _check_ros2_launch(rest):
    package, name = rest[0], rest[1] if len(rest) > 1 else ''
    if not (ROOT / 'src' / package).is_dir():
        return []
    launch = ROOT / 'src' / package / 'launch' / name
    if not launch.is_file():
        return [f'ros2 launch {package} {name}: no such file src/{package}/launch/{name}']
    declared = set(re.findall(r"DeclareLaunchArgument\(\s*'([^']+)'",
                              launch.read_text(encoding='utf-8')))
    arguments = dict(w.split(':=', 1) for w in rest[2:] if ':=' in w)
    problems = [f'ros2 launch {package} {name}: no launch argument {a}' for a in arguments
                if a not in declared]
    urls = [item for a, v in arguments.items() if a in URL_FLAGS for item in (a, v)]
    return problems + _check_urls(urls)


def _check_ros2_param(node, name):
    known = node_parameters()
    base = node.rstrip('/').rsplit('/', 1)[-1]
    if base not in known:
        return [f'ros2 param: no node named {base} (nodes: {", ".join(sorted(known))})']
    if name not in known[base]:
        return [f'ros2 param: {base} has no parameter {name}']
    return []


def _check_name(kind, name, made):
    """Check a topic or service ``name`` of the docs against the names the nodes create."""
    prefix = '/' + namespace() + '/'
    if name in made:
        return []
    if name.startswith(prefix):
        relative = name[len(prefix):]
        node, _, private = relative.partition('/')
        if relative in made or (private and '~/' + private in made
                                and node in node_parameters()):
            return []
        return [f'{kind} {name}: no node creates {relative!r} (under the namespace {prefix})']
    return [f'{kind} {name}: not under the namespace {prefix} of the launch file, and no '
            f'node creates it']


def _check_type(name):
    kind = name.rstrip('/').rsplit('/', 1)[-1]
    if re.search(r'\b' + re.escape(kind) + r'\b', source_text()) is None:
        return [f'type {name}: {kind} is used nowhere in src/']
    return []


def repo_path_problems(words):
    """Each path into the repository the words name that does not exist."""
    problems = []
    for i, word in enumerate(words):
        values = [word]
        for separator in (':=', '='):
            if separator in word:
                values.append(word.split(separator, 1)[1])
                break
        if i and words[i - 1] in CONFIG_NAME_FLAGS and '/' not in word:
            values.append('config/' + word)
        for value in values:
            problems += _missing(value)
    return problems


def _missing(value):
    installed = re.match(r'^install/([\w-]+)/share/\1/(config|launch)/(.+)$', value)
    if installed:
        package, folder, name = installed.groups()
        value = f'config/{name}' if folder == 'config' else f'src/{package}/launch/{name}'
    if value.split('/', 1)[0] not in REPO_DIRS or '/' not in value or '$' in value:
        return []
    if any(char in value for char in '*?['):
        return [] if list(ROOT.glob(value)) else [f'{value}: matches no file in the repository']
    return [] if (ROOT / value).exists() else [f'{value}: no such file in the repository']


CHECKS = {'make': check_make, 'ros2': check_ros2}


def problems_of(command):
    """List what is wrong with one command: names that do not exist, words not to type."""
    words = unwrap(command.words)
    if not words:
        return []
    check = check_python if PYTHON.match(Path(words[0]).name) else CHECKS.get(words[0])
    problems = [f'{word}: a placeholder, not a command to run as written'
                for word in command.words if PLACEHOLDER.match(word)]
    return problems + (check(words) if check else []) + repo_path_problems(command.words)


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_commands_name_what_exists(page):
    problems = [f'{command.where()}\n    {problem}' for command in COMMANDS
                if command.page == page for problem in problems_of(command)]
    assert not problems, '\n'.join(problems)


def test_the_commands_are_found():
    """The extraction sees the commands (a test of nothing would pass, too)."""
    seen = {' '.join(unwrap(c.words)[:2]) for c in COMMANDS}
    assert {'make demo', 'make test', 'colcon build', 'ros2 launch'} <= seen, sorted(seen)


# Links and pages.

def slug(heading):
    """Return the anchor GitHub gives a heading."""
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', heading).strip().lower()
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


def _fenced(page):
    return {n for b in blocks(page) for n in range(b.line, b.end + 1)}


@functools.lru_cache(maxsize=None)
def anchors(page):
    found, seen, fenced = set(), {}, _fenced(page)
    for number, line in enumerate(page.read_text(encoding='utf-8').splitlines(), 1):
        heading = re.match(r'^#{1,6}\s+(.*?)\s*#*\s*$', line)
        if heading and number not in fenced:
            base = slug(heading.group(1))
            count = seen.get(base, 0)
            seen[base] = count + 1
            found.add(base if not count else f'{base}-{count}')
    return found


def prose(page):
    """Return the page's text without its fenced blocks and inline code spans."""
    fenced = _fenced(page)
    lines = page.read_text(encoding='utf-8').splitlines()
    text = '\n'.join('' if n in fenced else line for n, line in enumerate(lines, 1))
    return re.sub(r'(`+)(?:(?!\1).)+\1', '', text)


def links(page):
    return LINK.findall(prose(page))


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    problems = []
    for target in links(page):
        if SCHEME.match(target):
            continue
        path, _, anchor = target.partition('#')
        resolved = (page.parent / path).resolve() if path else page
        if ROOT not in resolved.parents and resolved != ROOT:
            problems.append(f'{target}: outside the repository (a clone elsewhere lacks it)')
        elif not resolved.exists():
            problems.append(f'{target}: no such file')
        elif anchor and resolved.suffix == '.md' and anchor not in anchors(resolved):
            problems.append(f'{target}: no heading #{anchor} in {resolved.relative_to(ROOT)}')
    assert not problems, f'{page.relative_to(ROOT)}:\n  ' + '\n  '.join(problems)


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_fenced_block_says_its_language(page):
    bare = [b.line for b in blocks(page) if not b.lang]
    assert not bare, (f'{page.relative_to(ROOT)}: fenced blocks without a language at lines '
                      f'{bare} (sh for commands, text for the rest)')


@pytest.mark.parametrize('page', PAGES[1:], ids=lambda p: str(p.relative_to(ROOT)))
def test_each_docs_page_has_a_title_and_a_first_paragraph_and_a_link_from_the_readme(page):
    lines = [line for line in page.read_text(encoding='utf-8').splitlines() if line.strip()]
    assert lines and re.match(r'^# \S', lines[0]), f'{page.name}: no "# Title" first'
    assert len(lines) > 1 and not re.match(r'^(#|```|~~~|\||!\[|<|[-*+] |\d+\. )', lines[1]), (
        f'{page.name}: the title is not followed by a paragraph saying what the page is for')
    linked = {(README.parent / t.partition('#')[0]).resolve() for t in links(README)}
    assert page.resolve() in linked, f'README.md does not link to docs/{page.name}'


def test_the_two_commands_are_on_the_first_screen():
    first = [unwrap(c.words)[:2] for c in commands_of(README) if c.line <= FIRST_SCREEN]
    for target in ('demo', 'test'):
        assert ['make', target] in first, (
            f'make {target} is not in the first {FIRST_SCREEN} lines of README.md')


def test_the_bridges_transition_table_in_the_docs_is_the_codes():
    from pvtol_bridge import machine
    text = (ROOT / 'docs' / 'bridge.md').read_text(encoding='utf-8')
    found = re.search(r'<!-- machine\.diagram\(\) begins -->\n(.*?)\n<!-- machine\.diagram\(\) '
                      r'ends -->', text, re.S)
    assert found, 'docs/bridge.md has no generated transition table'
    assert found.group(1) == machine.diagram(), (
        'docs/bridge.md differs from machine.diagram(): paste its output between the markers')
    assert len(found.group(1).splitlines()) == len(machine.ROWS) + 2
