"""
`colcon build` (Debian's colcon + python3-colcon-ros) lays the package out as ROS expects.

This is what `ros2 run gyro_platform <executable>` and `--params-file` lookups rely on, on a real
ROS 2 Jazzy machine.  CI installs colcon (.ci/run); without it the test is skipped, saying so.
"""
import os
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


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    colcon = shutil.which('colcon')
    if colcon is None:
        pytest.skip('colcon not installed (apt-get install colcon python3-colcon-ros; '
                    '.ci/run does this)')
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'gyro_platform'
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        path = os.path.join(ROOT, name)
        if os.path.isdir(path):
            shutil.copytree(path, src / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
        else:
            shutil.copy(path, src / name)
    # Debian's colcon runs on Debian's python3; keep the venv's variables out of its way.
    env = {k: v for k, v in os.environ.items()
           if k not in ('VIRTUAL_ENV', 'PYTHONPATH', 'PYTHONHOME', 'AMENT_PREFIX_PATH')}
    env['PATH'] = '/usr/bin:/bin'
    done = subprocess.run([colcon, 'build', '--packages-select', 'gyro_platform'], cwd=ws,
                          env=env, capture_output=True, text=True, timeout=300)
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
        assert os.access(install / 'lib' / 'gyro_platform' / exe, os.X_OK), exe


def test_installed_executable_runs_like_ros2_run(workspace, ros_domain_id):
    """
    Run the installed executable as `ros2 run gyro_platform gyro_platform_node` would.

    `ros2 run gyro_platform gyro_platform_node` is lib/gyro_platform/gyro_platform_node under the
    prefix the ament index gives; run it with this venv's interpreter (Debian's python3 has no
    rclpy here) after sourcing install/setup.bash, with an invalid parameter: it must start, find
    its modules and config in the install space, and exit 2 with one line naming it.
    """
    venv_prefix = os.path.dirname(os.path.dirname(sys.executable))
    script = ('source install/setup.bash && export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:'
              f'{venv_prefix}" && '
              f'{sys.executable} -c "from ament_index_python.packages import get_package_prefix;'
              "print(get_package_prefix('gyro_platform'))\" && "
              f'{sys.executable} install/gyro_platform/lib/gyro_platform/gyro_platform_node '
              '--ros-args --params-file install/gyro_platform/share/gyro_platform/config/'
              'ins_platform.yaml -p max_step:=-1.0')
    done = subprocess.run(['bash', '-c', script], cwd=workspace, capture_output=True, text=True,
                          timeout=120, env=child_env(ros_domain_id))
    prefix = done.stdout.strip().splitlines()[0]
    assert prefix == str(workspace / 'install' / 'gyro_platform')
    assert done.returncode == 2, done.stdout + done.stderr
    errors = [line for line in done.stderr.splitlines() if 'max_step' in line]
    assert len(errors) == 1 and 'allowed' in errors[0]
