"""The opt-in compile-time XLA flag (railvib_jax.fast_cpu_compilation)."""

import subprocess
import sys

import numpy as np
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


def test_low_optimization_flag_is_appended_once_and_the_users_choice_wins(monkeypatch):
    monkeypatch.setattr(_compiler, "_jaxlib_version", lambda: _compiler._TESTED[0])
    env = {}
    assert rv.fast_cpu_compilation(env, low_optimization=True)
    assert env["XLA_FLAGS"].split() == [_compiler.FAST_COMPILATION_FLAG, _compiler.LOW_OPTIMIZATION_FLAG]
    assert rv.fast_cpu_compilation(env, low_optimization=True) and env["XLA_FLAGS"].count("optimization_level") == 1
    mine = {"XLA_FLAGS": "--xla_backend_optimization_level=3"}
    assert rv.fast_cpu_compilation(mine, low_optimization=True)
    assert mine["XLA_FLAGS"].split() == ["--xla_backend_optimization_level=3", _compiler.FAST_COMPILATION_FLAG]
    plain = {}
    assert rv.fast_cpu_compilation(plain) and "optimization_level" not in plain["XLA_FLAGS"]
    for bad in ("yes", 1, None):
        untouched = {}
        with pytest.raises(ValueError, match="low_optimization"):
            rv.fast_cpu_compilation(untouched, low_optimization=bad)
        assert untouched == {}


#: Run in a fresh interpreter under XLA_FLAGS given by argv[1]: a Table 1 parametric response
#: and its gradient w.r.t. every track field, a Timoshenko rail's receptance coefficients, a
#: two-wheel train's static response and the Green's function at two supports batched over
#: tracks, one line of float64 numbers per part on stdout.
_PROGRAMS = """
import os, sys
os.environ["XLA_FLAGS"] = sys.argv[1]
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
import railvib_jax as rv
t, w = rv.tracks.table1(), rv.vehicles.seed_wheel()
speeds = jnp.array([10.0, 25.0, 40.0])
amp = jax.jit(jax.vmap(lambda v: rv.sleeper_passing_amplitude(t, w, v)))(speeds)
grad = jax.jit(jax.grad(lambda tr: jnp.sum(jax.vmap(lambda v: rv.sleeper_passing_amplitude(tr, w, v))(speeds))))(t)
timo = rv.receptance_coefficients(rv.tracks.table1(rail_model="timoshenko"), 2 * np.pi * 900.0, 4)
train = rv.static_response(t, rv.trains.bogie(w, 2.5)).deflection
from railvib_jax import _green
def at_supports(tr):  # receivers on supports, batched: the bay reduction once split these between two bays
    l = tr.sleeper_spacing
    ops = _green.bay_operators(tr, 2 * np.pi * 1000.0)
    return jax.vmap(lambda s: _green.green_from_operators(ops, l, 0.5 * l + s * l, 0.5 * l))(jnp.array([2.0, 2.5]))
soft = rv.tracks.table1(pad_stiffness=60e6)
green = jax.jit(jax.vmap(at_supports))(rv.tracks.stack([soft, soft]))[0]
parts = [amp, *jax.tree_util.tree_leaves(grad), timo.real, timo.imag, train, green.real, green.imag]
for p in parts:
    print(" ".join(repr(float(x)) for x in np.ravel(np.asarray(p, dtype=float))))
"""


@pytest.mark.slow
def test_fast_compilation_gives_xla_defaults_results():
    """The flags change how XLA compiles, not what: the same programs under XLA's defaults and
    under both flags agree to rounding (a few ulp of float64, amplified by the conditioning of
    the parametric solve and the one-bay transfer matrices: 1e-12 relative to each part's
    largest entry)."""
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _PROGRAMS, flags], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for flags in ("", f"{_compiler.FAST_COMPILATION_FLAG} {_compiler.LOW_OPTIMIZATION_FLAG}")
    ]
    runs = []
    for proc in procs:  # side by side
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err[-2000:]
        runs.append([np.array([float(x) for x in line.split()]) for line in out.splitlines()])
    default, fast = runs
    assert len(default) == len(fast) == 1 + len(rv.tracks.FLOAT_FIELDS) + 5
    for k, (a, b) in enumerate(zip(fast, default)):
        assert a.shape == b.shape and np.all(np.isfinite(b)), k
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-12 * np.max(np.abs(b)), err_msg=f"part {k}")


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
