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
