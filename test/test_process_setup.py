"""disco_core.process_setup: the entry points' one place for the process environment."""
import pytest

from disco_core.process_setup import OFFLINE_ENV, RENDER_ENV, THREAD_VARS, configure_process


def test_it_sets_rendering_and_offline_flags_where_the_environment_is_silent():
    env = {}
    set_now = configure_process(environ=env)
    assert env == {**RENDER_ENV, **OFFLINE_ENV} == set_now
    assert not any(var in env for var in THREAD_VARS)   # threads untouched unless asked


def test_a_value_the_user_set_wins():
    env = {"MUJOCO_GL": "osmesa", "OMP_NUM_THREADS": "4"}
    set_now = configure_process(threads=1, environ=env)
    assert env["MUJOCO_GL"] == "osmesa" and env["OMP_NUM_THREADS"] == "4"
    assert "MUJOCO_GL" not in set_now and set_now["MKL_NUM_THREADS"] == "1"


def test_zero_threads_is_refused_naming_the_argument():
    with pytest.raises(ValueError, match="threads"):
        configure_process(threads=0, environ={})


def test_threads_reach_torch_through_the_environment_without_importing_it_early():
    import subprocess
    import sys

    code = ("import os, sys\n"
            "for v in ('OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'OPENBLAS_NUM_THREADS'): os.environ.pop(v, None)\n"
            "from disco_core.process_setup import configure_process\n"
            "configure_process(threads=1)\n"
            "assert 'torch' not in sys.modules, 'imported torch at set-up'\n"
            "import torch\n"
            "print(torch.get_num_threads())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1"
