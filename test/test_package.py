"""The package as ROS 2 sees it: colcon build, ament index, linters."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main

ROOT = Path(__file__).resolve().parents[1]
#: The whole package: the numpy core, the ROS layer, the tests and the benchmarks.
LINTED = ['hydrofdi_ros', 'test', 'bench', 'setup.py']
EXECUTABLES = ('plant_simulator', 'fault_model', 'detector')


def test_flake8():
    os.chdir(ROOT)
    rc, errors = main_with_errors(argv=['--config', 'setup.cfg', *LINTED])
    assert rc == 0, f'{len(errors)} flake8 errors:\n' + '\n'.join(errors)


def test_pep257():
    os.chdir(ROOT)
    assert pep257_main(argv=LINTED) == 0, 'docstring style errors'


def test_colcon_build_installs_the_nodes(tmp_path):
    src = tmp_path / 'src' / 'hydrofdi_ros'
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', '__pycache__', '*.egg-info', '.pytest_cache'))
    bin_dir = Path(sys.executable).parent
    env = dict(os.environ, PATH=f'{bin_dir}{os.pathsep}{os.environ["PATH"]}')
    subprocess.run([str(bin_dir / 'colcon'), 'build'],
                   cwd=tmp_path, env=env, check=True, capture_output=True, timeout=300)
    install = tmp_path / 'install'
    env['AMENT_PREFIX_PATH'] = f'{install / "hydrofdi_ros"}{os.pathsep}' \
                               f'{os.environ.get("AMENT_PREFIX_PATH", "")}'
    site = install / 'hydrofdi_ros' / 'lib' / f'python{sys.version_info[0]}.{sys.version_info[1]}'
    env['PYTHONPATH'] = str(site / 'site-packages')
    prefix = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python import get_package_prefix as p;'
         ' print(p("hydrofdi_ros"))'], env=env, check=True, capture_output=True, text=True)
    assert Path(prefix.stdout.strip()) == install / 'hydrofdi_ros'
    lib = install / 'hydrofdi_ros' / 'lib' / 'hydrofdi_ros'
    share = install / 'hydrofdi_ros' / 'share' / 'hydrofdi_ros'
    assert (share / 'package.xml').exists() and (share / 'config' / 'actuator.yaml').exists()
    for name in EXECUTABLES:
        exe = lib / name
        assert os.access(exe, os.X_OK), exe
        # A bad parameter makes each node start, read its parameters and stop at once.
        run = subprocess.run([str(exe), '--ros-args', '-p', 'piston_area:=5.0'], env=env,
                             capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and 'piston_area' in run.stdout + run.stderr, run
