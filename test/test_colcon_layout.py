"""
`colcon build` (Debian's colcon + python3-colcon-ros) as docs/node.md's recipe does it, then run.

The "ROS from pip" recipe is taken from docs/node.md and run as written on a copy of
the package (with this venv for `.venv`): activate the venv, `colcon build`, source
`install/setup.bash`.  Then the install must have the layout ROS expects (what
`ros2 run gyro_platform <executable>` and `--params-file` lookups rely on) and executables whose
`#!/usr/bin/env python3` shebang runs them on the venv's Python, which holds rclpy and numpy:
run directly, `--help` exits 0 and an invalid parameter is refused by the started node (exit 2),
not by `No module named 'numpy'`.  CI installs colcon (.ci/run); without it the test is skipped,
saying so.
"""
import os
import re
import shutil
import subprocess
import sys

from conftest import child_env
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
PACKAGE_FILES = ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'gyro_platform', 'config',
                 'launch', 'foxglove')
EXECUTABLES = ('gyro_platform_node', 'base_motion', 'recorder', 'gyro-platform')
SYSTEMS = ('schuler_pendulum', 'physical_pendulum', 'ins_platform', 'gyroframe',
           'instrument_vertical', 'gyrohorizoncompass', 'lagrange_top', 'general')
VENV = sys.prefix


def readme_recipe() -> list[str]:
    """Return the commands of the colcon recipe for ROS from pip (docs/node.md), one a line."""
    with open(os.path.join(ROOT, 'docs', 'node.md'), encoding='utf-8') as f:
        text = f.read()
    section = text[text.index('## Building with colcon'):]
    block = re.search(r'```bash\n(.*?)```', section, re.S).group(1)
    lines = block.replace('\\\n', ' ').splitlines()
    return [line.split('  #')[0].strip() for line in lines if line.strip()]


def _env(ros_domain_id: int) -> dict:
    """Return a user's shell before the recipe: no venv, no ROS, Debian's tools on PATH."""
    env = child_env(ros_domain_id)
    for name in ('VIRTUAL_ENV', 'PYTHONPATH', 'PYTHONHOME', 'AMENT_PREFIX_PATH'):
        env.pop(name, None)
    env['PATH'] = '/usr/bin:/bin'
    return env


def _bash(script: str, cwd, env, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run(['bash', '-c', script], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope='module')
def recipe():
    """Return the recipe's steps: (set-up up to sourcing install/, the node's command line)."""
    steps = readme_recipe()
    setup = steps[:steps.index('source install/setup.bash') + 1]
    assert setup[0] == 'source .venv/bin/activate'
    setup[0] = f'source {VENV}/bin/activate'
    node = [s for s in steps if 'gyro_platform_node' in s]
    assert len(node) == 1
    return setup, node[0]


@pytest.fixture(scope='module')
def workspace(tmp_path_factory, recipe, ros_domain_id):
    if shutil.which('colcon', path='/usr/bin:/bin') is None:
        pytest.skip('colcon not installed (apt-get install colcon python3-colcon-ros; '
                    '.ci/run does this)')
    ws = tmp_path_factory.mktemp('clone')
    for name in PACKAGE_FILES:
        path = os.path.join(ROOT, name)
        if os.path.isdir(path):
            shutil.copytree(path, ws / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
        else:
            shutil.copy(path, ws / name)
    setup, _ = recipe
    done = _bash(' && '.join(setup), ws, _env(ros_domain_id))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return ws


def test_install_layout(workspace):
    install = workspace / 'install' / 'gyro_platform'
    assert (install / 'share/ament_index/resource_index/packages/gyro_platform').is_file()
    assert (install / 'share/gyro_platform/package.xml').is_file()
    configs = sorted(p.stem for p in (install / 'share/gyro_platform/config').glob('*.yaml'))
    repo_configs = sorted(f[:-5] for f in os.listdir(os.path.join(ROOT, 'config'))
                          if f.endswith('.yaml'))
    assert configs == repo_configs and set(SYSTEMS) <= set(configs)   # one per system, and more
    share = install / 'share/gyro_platform'
    assert [p.name for p in (share / 'launch').iterdir()] == ['gyro_platform.launch.py']
    assert [p.name for p in (share / 'foxglove').iterdir()] == ['gyro_platform.json']
    for name in ('launch/gyro_platform.launch.py', 'foxglove/gyro_platform.json'):
        with open(os.path.join(ROOT, name), 'rb') as f:
            assert (share / name).read_bytes() == f.read(), name
    for exe in EXECUTABLES:
        path = install / 'lib' / 'gyro_platform' / exe
        assert os.access(path, os.X_OK), exe
        with open(path) as f:
            assert f.readline() == '#!/usr/bin/env python3\n', exe


def test_installed_executables_run_on_the_active_venv(workspace, recipe, ros_domain_id):
    """Run each installed executable through its shebang, as `ros2 run` would, with --help."""
    setup, _ = recipe
    lib = 'install/gyro_platform/lib/gyro_platform'
    script = ' && '.join(setup[:1] + ['source install/setup.bash'] + [
        '(cd / && python3 -c "import gyro_platform, ament_index_python.packages as a; '
        "print(gyro_platform.__file__); print(a.get_package_prefix('gyro_platform'))\")"] + [
        f'{lib}/{exe} --help > {exe}.help' for exe in EXECUTABLES])
    done = _bash(script, workspace, _env(ros_domain_id), timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    module, prefix = done.stdout.strip().splitlines()[-2:]
    install = workspace / 'install' / 'gyro_platform'
    assert module.startswith(str(install / 'lib')), module       # install/ first on the path
    assert prefix == str(install)
    node_help = (workspace / 'gyro_platform_node.help').read_text()
    assert 'max_step (float) = 0.01 [s]' in node_help
    assert 'wait_for_subscribers (int) = 0' in (workspace / 'base_motion.help').read_text()
    assert 'flush_period (float) = 0.5 [s]' in (workspace / 'recorder.help').read_text()
    assert 'replay' in (workspace / 'gyro-platform.help').read_text()


def test_readme_node_command_starts_the_installed_node(workspace, recipe, ros_domain_id):
    """
    The recipe's node command line, as written, with one invalid parameter added.

    The node starts on the venv's Python, finds its modules and its params file in the
    install space, and refuses the parameter: exit 2 with one line naming it.
    """
    setup, node = recipe
    script = ' && '.join(setup[:1] + ['source install/setup.bash']) + \
        f' && {node} -p max_step:=-1.0'
    done = _bash(script, workspace, _env(ros_domain_id), timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert 'numpy' not in done.stderr and 'rclpy' not in done.stderr
    errors = [line for line in done.stderr.splitlines() if 'max_step' in line]
    assert len(errors) == 1 and 'allowed' in errors[0]


def test_without_the_venv_the_scripts_say_what_is_missing(workspace, ros_domain_id):
    """The shebang picks the first python3: Debian's has no numpy here (what the README says)."""
    if subprocess.run(['/usr/bin/python3', '-c', 'import numpy'],
                      capture_output=True).returncode == 0:
        pytest.skip("Debian's python3 has numpy on this machine")
    done = _bash('source install/setup.bash && install/gyro_platform/lib/gyro_platform/'
                 'gyro_platform_node --help', workspace, _env(ros_domain_id), timeout=60)
    assert done.returncode != 0
    assert "No module named 'numpy'" in done.stderr or "No module named 'rclpy'" in done.stderr
