"""
Every params file goes through one bounded loader (gyro_platform.node_parameters).

Hostile or mistaken files (an alias loop, an alias bomb, 5 000 nested brackets, 50 MB, 200 000
keys, a 400-digit integer) end in one line naming the file, the key or the limit, exit 2,
no traceback and no hang, whichever command reads them.
"""
import os
import subprocess
import sys

from gyro_platform.core.parameters import ParameterError
from gyro_platform.node_parameters import check_params_file, load_params_file
from gyro_platform.params_file import load_yaml_text, MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES
import pytest

HEAD = '/**:\n  ros__parameters:\n'


def _bomb() -> str:
    lines = ['a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    prev = 'a'
    for name in 'bcdefghi':                        # 9^9 strings once expanded
        lines.append(f'{name}: &{name} [' + ', '.join([f'*{prev}'] * 9) + ']')
        prev = name
    return '\n'.join(lines) + '\n'


HOSTILE = {
    'alias_loop': ('gyro_platform_node: &n {again: *n}\n', 'YAML alias *n refused'),
    'alias_bomb': (_bomb(), 'YAML alias *a refused'),
    'nested': ('x: ' + '[' * 5000 + ']' * 5000 + '\n',
               f'nested deeper than {MAX_DEPTH} levels (limit {MAX_DEPTH})'),
    'many_keys': (HEAD + ''.join(f'    k{i}: 1\n' for i in range(200_000)),
                  f'more than the limit of {MAX_FILE_BYTES} bytes'),
    'many_nodes': ('[' + '0,' * 400_000 + '0]\n', f'more than {MAX_NODES} YAML nodes'),
    'huge_int': (HEAD + '    drift_rate: [' + '9' * 400 + ', 0.0, 0.0]\n',
                 "parameter 'drift_rate': "),
}


@pytest.fixture(scope='module')
def hostile(tmp_path_factory):
    """Write the hostile files, and a 50 MB one; their paths by name."""
    folder = tmp_path_factory.mktemp('hostile')
    paths = {}
    for name, (text, _) in HOSTILE.items():
        paths[name] = folder / f'{name}.yaml'
        paths[name].write_text(text)
    paths['50MB'] = folder / '50MB.yaml'
    with open(paths['50MB'], 'wb') as f:
        f.truncate(50 << 20)          # sparse: 50 MB of zeros
    return paths


@pytest.mark.parametrize('name', sorted(HOSTILE))
def test_hostile_files_are_one_line_errors_in_every_reader(hostile, name):
    want = HOSTILE[name][1]
    for read in (load_params_file, check_params_file):
        with pytest.raises(ParameterError) as err:
            read(str(hostile[name]))
        text = str(err.value)
        assert want in text and '\n' not in text and len(text) < 300, text
        assert str(hostile[name]) in text         # the file is named


def test_huge_integer_names_the_key_and_the_limit(hostile):
    with pytest.raises(ParameterError) as err:
        load_params_file(str(hostile['huge_int']))
    assert str(err.value) == (f"parameter 'drift_rate': {hostile['huge_int']} (line 3): "
                              'integer of 400 digits out of range (limit |value| < 2^63)')


def test_size_limit_is_checked_before_reading(hostile):
    with pytest.raises(ParameterError, match=f'52428800 bytes, more than the limit of '
                                             f'{MAX_FILE_BYTES} bytes'):
        load_params_file(str(hostile['50MB']))
    with pytest.raises(ParameterError, match='not a regular file'):
        load_params_file(os.path.dirname(hostile['50MB']))


def test_ordinary_files_still_load(tmp_path):
    """Limits far above any real file: every config/*.yaml loads; anchors-free YAML parses."""
    config = os.path.join(os.path.dirname(__file__), '..', 'config')
    for name in sorted(os.listdir(config)):
        if name.endswith('.yaml'):
            values = load_params_file(os.path.join(config, name))
            assert values['system']
    assert load_yaml_text('a: [1, 2, {b: -9223372036854775807}]') == {
        'a': [1, 2, {'b': -9223372036854775807}]}
    with pytest.raises(ParameterError, match='out of range'):
        load_yaml_text('a: 9223372036854775808')
    with pytest.raises(ParameterError, match=r'line 2'):
        load_yaml_text('a: 1\nb: *x\n')


@pytest.mark.parametrize('command', [['budget', '--duration', '60', '--params'],
                                     ['sweep', '--monte-carlo', '2', '--params'],
                                     ['replay', 'nobag', '--params']])
def test_every_command_refuses_them_in_one_line(hostile, tmp_path, command):
    """Subprocess runs: exit 2, one line on stderr, no traceback, in bounded time."""
    exe = os.path.join(os.path.dirname(sys.executable), 'gyro-platform')
    names = ('alias_bomb', 'nested', 'huge_int', '50MB') if command[0] == 'budget' else (
        'alias_loop', 'huge_int')
    for name in names:
        done = subprocess.run([exe] + command + [str(hostile[name]), '-o',
                                                 str(tmp_path / 'out')],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert done.returncode == 2, (name, done.stderr)
        assert done.stderr.count('\n') == 1 and 'Traceback' not in done.stderr, done.stderr
        assert done.stderr.startswith('gyro-platform: error: ') and str(hostile[name]) in \
            done.stderr
        assert not (tmp_path / 'out').exists()
