"""
launch/gyro_platform.launch.py names only executables, parameters and configs that exist.

ROS 2 launch is not on PyPI (no wheels of launch or launch_ros), so the file is read with
``ast``: every ``executable=`` is one of setup.py's console_scripts, every parameter it passes
is a row of the table of that executable, every config it can select is in config/, and every
launch argument it uses is declared.  It is also run once against stand-ins of the launch API
that only record what they are given, which catches names the AST cannot (a typo, a missing
import).
"""
import ast
import os
import sys
import types

from gyro_platform.core.scenarios import SCENARIOS
from gyro_platform.node_parameters import BUILTIN_NAMES, NODE_PARAMETERS
from gyro_platform.ros.base_motion import BASE_MOTION_PARAMETERS
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
LAUNCH = os.path.join(ROOT, 'launch', 'gyro_platform.launch.py')
ARGUMENTS = {'system', 'with_base_motion', 'scenario', 'record', 'bag_path', 'use_sim_time'}
TABLES = {'gyro_platform_node': {s.name for s in NODE_PARAMETERS} | set(BUILTIN_NAMES),
          'base_motion': {s.name for s in BASE_MOTION_PARAMETERS} | set(BUILTIN_NAMES)}


def _tree(path):
    with open(path, encoding='utf-8') as f:
        return ast.parse(f.read(), filename=path)


def _calls(tree, name):
    """Return every call of ``name`` (``Name(...)`` or ``module.Name(...)``)."""
    def called(node):
        f = node.func
        return f.id if isinstance(f, ast.Name) else getattr(f, 'attr', None)
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and called(n) == name]


def _keyword(call, name):
    return next((k.value for k in call.keywords if k.arg == name), None)


def _constants(tree):
    """Module-level NAME = (tuple of strings) assignments, e.g. SYSTEMS."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, (ast.Tuple, ast.List)):
            for target in node.targets:
                out[target.id] = ast.literal_eval(node.value)
    return out


def _literal(node, constants):
    return constants[node.id] if isinstance(node, ast.Name) else ast.literal_eval(node)


def console_scripts():
    """Return the console_scripts names of setup.py's entry_points (read with ast)."""
    for node in ast.walk(_tree(os.path.join(ROOT, 'setup.py'))):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return {s.split('=')[0].strip() for s in ast.literal_eval(value)}
    raise AssertionError('setup.py has no console_scripts')


@pytest.fixture(scope='module')
def tree():
    return _tree(LAUNCH)


def test_executables_and_package(tree):
    nodes = _calls(tree, 'Node')
    assert len(nodes) == 2
    scripts = console_scripts()
    assert scripts == {'gyro_platform_node', 'base_motion', 'recorder', 'gyro-platform'}
    executables = []
    for node in nodes:
        assert ast.literal_eval(_keyword(node, 'package')) == 'gyro_platform'
        executable = ast.literal_eval(_keyword(node, 'executable'))
        assert executable in scripts, executable
        executables.append(executable)
    assert executables == ['gyro_platform_node', 'base_motion']
    # base_motion only when asked for
    condition = _keyword(nodes[1], 'condition')
    assert condition.func.id == 'IfCondition'
    assert condition.args[0].id == 'with_base_motion'


def test_parameters_exist_in_the_tables(tree):
    for node in _calls(tree, 'Node'):
        table = TABLES[ast.literal_eval(_keyword(node, 'executable'))]
        params = _keyword(node, 'parameters')
        names = [ast.literal_eval(k) for item in params.elts if isinstance(item, ast.Dict)
                 for k in item.keys]
        assert names
        for name in names:
            assert name in table, f'{name} is not a parameter of that executable'


def test_every_selectable_config_exists(tree):
    constants = _constants(tree)
    declared = {ast.literal_eval(c.args[0]): c for c in _calls(tree, 'DeclareLaunchArgument')}
    system = declared['system']
    choices = set(_literal(_keyword(system, 'choices'), constants))
    assert ast.literal_eval(_keyword(system, 'default_value')) in choices
    configs = {f[:-len('.yaml')] for f in os.listdir(os.path.join(ROOT, 'config'))
               if f.endswith('.yaml')}
    assert choices == configs            # each config selectable, each choice installed
    # the path the node loads: <share of gyro_platform>/config/<system>.yaml
    join = _calls(tree, 'PathJoinSubstitution')
    assert len(join) == 1
    share, folder, name = join[0].args[0].elts
    assert ast.literal_eval(share.args[0]) == 'gyro_platform' and share.func.id == \
        'FindPackageShare'
    assert ast.literal_eval(folder) == 'config'
    assert [ast.dump(e) for e in name.elts] == [ast.dump(ast.Name('system', ast.Load())),
                                                ast.dump(ast.Constant('.yaml'))]
    scenario = declared['scenario']
    assert set(_literal(_keyword(scenario, 'choices'), constants)) == set(SCENARIOS)
    assert ast.literal_eval(_keyword(scenario, 'default_value')) in SCENARIOS


def test_launch_arguments_are_declared_and_used(tree):
    declared = {ast.literal_eval(c.args[0]) for c in _calls(tree, 'DeclareLaunchArgument')}
    used = {ast.literal_eval(c.args[0]) for c in _calls(tree, 'LaunchConfiguration')}
    assert declared == used == ARGUMENTS
    defaults = {ast.literal_eval(c.args[0]): ast.literal_eval(_keyword(c, 'default_value'))
                for c in _calls(tree, 'DeclareLaunchArgument')}
    assert defaults['with_base_motion'] == defaults['record'] == 'false'
    assert defaults['use_sim_time'] == 'false' and defaults['bag_path'] == ''
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert {m.split('.')[0] for m in imported} == {'launch', 'launch_ros'}


class _Recorded:
    """Stand-in for a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stand_ins(monkeypatch):
    modules = {
        'launch': ('LaunchDescription',), 'launch.actions': ('DeclareLaunchArgument',),
        'launch.conditions': ('IfCondition',),
        'launch.substitutions': ('LaunchConfiguration', 'PathJoinSubstitution'),
        'launch_ros.actions': ('Node',), 'launch_ros.parameter_descriptions': ('ParameterValue',),
        'launch_ros.substitutions': ('FindPackageShare',), 'launch_ros': ()}
    for name, classes in modules.items():
        module = types.ModuleType(name)
        for cls in classes:
            setattr(module, cls, type(cls, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, name, module)


def test_generate_launch_description_runs(monkeypatch):
    _stand_ins(monkeypatch)
    namespace = {'__name__': 'gyro_platform_launch'}
    with open(LAUNCH, encoding='utf-8') as f:
        exec(compile(f.read(), LAUNCH, 'exec'), namespace)
    description = namespace['generate_launch_description']()
    actions = description.args[0]
    names = [type(a).__name__ for a in actions]
    assert names == ['DeclareLaunchArgument'] * 6 + ['Node', 'Node']
    node, motion = actions[6:]
    config, overrides = node.kwargs['parameters']
    assert type(config).__name__ == 'PathJoinSubstitution'
    share, folder, (system, suffix) = config.args[0]
    assert (share.args, folder, system.args, suffix) == (('gyro_platform',), 'config',
                                                         ('system',), '.yaml')
    assert overrides['bag_path'].kwargs == {'value_type': str}
    assert overrides['record'].args[0].args == ('record',)
    assert motion.kwargs['condition'].args[0].args == ('with_base_motion',)
    assert motion.kwargs['parameters'][0]['publish_clock'].args[0].args == ('use_sim_time',)
