"""The opt-in compile-time XLA flag (railvib_jax.fast_cpu_compilation)."""

import subprocess
import sys

import pytest

import railvib_jax as rv
from railvib_jax import _compiler


def test_flag_is_appended_once_and_the_users_choice_wins(monkeypatch):
    monkeypatch.setattr(_compiler, "_jaxlib_version", lambda: _compiler._TESTED[0])
    env = {"XLA_FLAGS": "--xla_dump_to=/tmp/x"}
    assert rv.fast_cpu_compilation(env)
    assert env["XLA_FLAGS"] == "--xla_dump_to=/tmp/x " + _compiler.FAST_COMPILATION_FLAG
    assert rv.fast_cpu_compilation(env) and env["XLA_FLAGS"].count("fusion_emitters") == 1
    mine = {"XLA_FLAGS": "--xla_cpu_use_fusion_emitters=true"}
    assert not rv.fast_cpu_compilation(mine) and mine["XLA_FLAGS"] == "--xla_cpu_use_fusion_emitters=true"


def test_untested_jaxlib_is_left_alone(monkeypatch):
    for version in (None, (0, 4), _compiler._TESTED[1]):
        monkeypatch.setattr(_compiler, "_jaxlib_version", lambda v=version: v)
        env = {}
        assert not rv.fast_cpu_compilation(env) and "XLA_FLAGS" not in env


@pytest.mark.slow
def test_importing_the_library_starts_no_backend():
    """The flag works only if nothing computed before it: importing railvib_jax must not
    create an array (XLA reads XLA_FLAGS when its CPU client is created)."""
    code = "import railvib_jax; from jax._src import xla_bridge; print(xla_bridge.backends_are_initialized())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
