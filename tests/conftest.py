"""Test configuration: float64, rank promotion raises, shared helpers."""

import railvib_jax  # creates no array, so XLA has not read its flags yet

# Before the first computation: ~35 % shorter XLA compiles, same results.  Not LLVM's O1 (the
# command line's ``low_optimization``): it changes rounding by a few ulp, and the suite's
# rounding-level checks are stated for XLA's default code generation; tests/test_compiler.py
# bounds that difference.
railvib_jax.fast_cpu_compilation()

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

rv = railvib_jax

#: Frequencies [Hz] for checks against independent methods: static, the wheel/track
#: resonance region, pass and stop bands, the pinned-pinned frequency, high frequencies.
CHECK_FREQUENCIES_HZ = (
    0.0,
    5.0,
    20.0,
    50.0,
    100.0,
    200.0,
    350.0,
    500.0,
    700.0,
    900.0,
    927.0,
    1200.0,
    1600.0,
    2000.0,
    2500.0,
)


#: EN 15461:2008, Figure 2: the measuring positions from the excitation point, in sleeper spans
#: (typed from the standard here, independently of railvib_jax._decay).
# fmt: off
EN15461_FIGURE2_SPANS = np.array([0, 0.25, 0.5, 0.75, 1, 1.25, 1.5, 1.75, 2, 2.25, 2.5, 3, 3.5, 4, 5, 6, 7, 8, 10, 12, 16,
                                  20, 24, 30, 36, 42, 48, 54, 66], dtype=float)
# fmt: on


#: Perturbation scales [field unit] of the float Track fields whose Table 1 value is zero, for
#: finite differences (a typical value: the model is analytic through zero, so central
#: differences may step across the physical bound).
ZERO_FIELD_SCALES = {
    "pad_damping": 1e4,
    "usp_compliance": 2e-8,
    "ballast_mass_per_length": 500.0,
    "subgrade_compliance": 1e-8,
}


def assert_close(actual, desired, rtol, atol=0.0, err_msg=""):
    """The one closeness check: complex-aware, tolerance stated by the caller's error model."""
    np.testing.assert_allclose(np.asarray(actual), np.asarray(desired), rtol=rtol, atol=atol, err_msg=err_msg)


@pytest.fixture(scope="session")
def table1():
    return rv.tracks.table1()


def all_test_tracks():
    """Table 1 and the figure variants, plus the other sleeper models and loadings."""
    out = {"table1": rv.tracks.table1()}
    for fig in (6, 7, 8, 9, 11, 12, 13):
        for label, track in rv.tracks.figure_variants(fig).items():
            out[f"fig{fig}: {label}"] = track
    out["rigid sleeper"] = rv.Track(sleeper_model="rigid")
    out["mass sleeper"] = rv.Track(sleeper_model="mass")
    out["both rails"] = rv.Track(sleeper_loading="both-rails")
    out["pad damping"] = rv.Track(pad_damping=2e4)
    return out


@pytest.fixture(autouse=True)
def _no_user_cache(monkeypatch):
    """``optimise.cli.main`` called in a test never switches on the user's persistent cache
    (``~/.cache/railvib-jax``): it would write there, and the rest of that worker's tests would
    read programs compiled by earlier runs."""
    monkeypatch.setenv("RAILVIB_NO_CACHE", "1")


@pytest.fixture(scope="session")
def cli_env(tmp_path_factory):
    """Environment for ``railvib`` subprocesses: the persistent compilation cache on (as a user
    runs it) in one folder shared by the session's subprocesses, not the user's: a later
    process loads what an earlier one compiled instead of compiling it again."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "RAILVIB_NO_CACHE"}
    env["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("xdg-cache"))
    return env


def _compile_log():
    """With ``RAILVIB_TEST_COMPILE_LOG=FILE``, append one line per XLA compilation (test, program,
    seconds, a digest of the program) to FILE: where the suite's time goes (compilation
    dominates it), and how many distinct programs it compiles.  The digest is of the StableHLO
    text with long integers (the addresses of host callbacks, which differ per process) blanked."""
    import hashlib
    import os
    import re

    path = os.environ.get("RAILVIB_TEST_COMPILE_LOG")
    if not path:
        return
    import jax.monitoring
    from jax._src import compiler

    current = {"test": "collection", "digest": "?"}
    compile_or_get_cached = compiler.compile_or_get_cached

    def digesting(backend, computation, *args, **kwargs):
        text = re.sub(r"\d{9,}", "#", str(computation))
        current["digest"] = hashlib.sha1(text.encode()).hexdigest()[:16]
        return compile_or_get_cached(backend, computation, *args, **kwargs)

    compiler.compile_or_get_cached = digesting

    def listener(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            with open(path, "a") as fh:
                name = kwargs.get("fun_name", "?")
                fh.write(f"{current['test']}\t{name}\t{duration:.3f}\t{current['digest']}\n")
        elif event == "/jax/compilation_cache/cache_retrieval_time_sec":
            with open(path, "a") as fh:
                fh.write(f"{current['test']}\t(read from a persistent cache)\t{duration:.3f}\n")

    jax.monitoring.register_event_duration_secs_listener(listener)
    return current


_COMPILES = _compile_log()


@pytest.fixture(autouse=True)
def _name_compiles(request):
    if _COMPILES is not None:
        _COMPILES["test"] = request.node.nodeid
    yield


def at_lower_bound(name: str, value: float) -> bool:
    """Whether a Track field sits at the inclusive lower end of its range (a zero damping, a
    dynamic ratio of 1): the library's run-time checks refuse values below it, so finite
    differences there must be one-sided."""
    from railvib_jax.tracks import _RULES

    rule = _RULES.get(name)
    return rule is not None and rule[2] and value == rule[1]


#: Doctests whose examples compile a whole solve (a train's, the static design's): in the slow
#: set like the tests that do (CI runs them; the inner loop keeps the other examples).
SLOW_DOCTESTS = (
    "railvib_jax._parametric.parametric_response",
    "railvib_jax._transfer.transfer_coefficients",
    "railvib_jax._design.static_response",
)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        if isinstance(item, pytest.DoctestItem) and item.name in SLOW_DOCTESTS:
            item.add_marker(pytest.mark.slow)
