"""The railvib command line (run in-process through main(); one subprocess for the script)."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

from optimise import cache, cli
from optimise.cli import main


@pytest.mark.slow
def test_targets_json_and_track_file(tmp_path, capsys):
    assert main(["targets", "--json"]) == 0
    stiff = json.loads(capsys.readouterr().out)
    assert abs(stiff["a1_static_m_per_N"] + 82.5e-12) < 0.005 * 82.5e-12
    assert abs(stiff["sleeper_passing_amplitude_low_speed_m"] - 16.5e-6) < 0.005 * 16.5e-6
    assert abs(stiff["pinned_pinned_frequency_hz"] - 927) < 5
    f = tmp_path / "t.toml"
    f.write_text('preset = "table1"\npad_stiffness = 60e6\nsleeper_model = "rigid"\n')
    assert main(["targets", "--track", str(f), "--json"]) == 0
    soft = json.loads(capsys.readouterr().out)
    assert abs(soft["a1_static_m_per_N"]) < abs(stiff["a1_static_m_per_N"])  # softer pad: less bay variation


@pytest.mark.parametrize(
    "argv, message",
    [
        (["targets", "--track", "nope"], "neither a preset"),
        (["targets", "--track", "missing.toml"], "cannot read"),
        (["targets", "--load", "-5"], "--load must be a finite number > 0"),
        (["targets", "--load", "abc"], "--load must be a number"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_one_line_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        code = main(argv)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    "content, message",
    [
        ("pad_stiffness = -3\n", "pad_stiffness=-3 N/m is outside the allowed range"),
        ("pad_stifness = 3e8\n", "unknown field 'pad_stifness'"),
        ("pad_stiffness = 'soft'\n", "must be a number"),
        ("pad_stiffness = \n", "not valid TOML"),
    ],
)
def test_bad_track_files(tmp_path, content, message, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(content)
    assert main(["targets", "--track", str(f)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.slow
def test_cache_switches(monkeypatch, capsys):
    """The persistent cache is on by default; --no-cache (before or after the subcommand) and
    RAILVIB_NO_CACHE=1 switch it off."""
    calls = []
    monkeypatch.setattr(cli, "enable_compilation_cache", lambda *args: calls.append(args))
    monkeypatch.delenv("RAILVIB_NO_CACHE")
    monkeypatch.setenv("EQX_ON_ERROR", "raise")  # main() would set it for the cache (restored after)
    for argv, enabled in ((["targets"], 1), (["targets", "--no-cache"], 0), (["--no-cache", "targets"], 0)):
        calls.clear()
        assert main([*argv, "--json"]) == 0
        assert len(calls) == enabled, argv
    monkeypatch.setenv("RAILVIB_NO_CACHE", "1")
    calls.clear()
    assert main(["targets", "--json"]) == 0 and not calls
    capsys.readouterr()


def test_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.cache_dir() == tmp_path / "railvib-jax" / "jax"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cache.cache_dir() == tmp_path / ".cache" / "railvib-jax" / "jax"
    # The XDG Base Directory rules: a relative or empty XDG_CACHE_HOME is ignored.
    for value in ("relative/cache", "", "."):
        monkeypatch.setenv("XDG_CACHE_HOME", value)
        assert cache.cache_dir() == tmp_path / ".cache" / "railvib-jax" / "jax"
    # An empty or relative HOME: the password database's home, never the working directory or /.
    import pwd

    for value in ("", "relative"):
        monkeypatch.setenv("HOME", value)
        path = cache.cache_dir()
        assert path.is_absolute() and path != pathlib.Path("/.cache/railvib-jax/jax")
        home = pwd.getpwuid(os.getuid()).pw_dir
        if os.path.isabs(home) and home != "/":
            assert path == pathlib.Path(home) / ".cache" / "railvib-jax" / "jax"


@pytest.mark.slow
def test_unwritable_cache_is_one_line_once(tmp_path):
    """A cache folder that cannot be created or written: one note, the command still runs."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder\n")
    env = {k: v for k, v in os.environ.items() if k != "RAILVIB_NO_CACHE"}
    env["XDG_CACHE_HOME"] = str(blocker / "cache")
    out = subprocess.run(
        [sys.executable, "-m", "optimise.cli", "targets"], capture_output=True, text=True, env=env, timeout=300
    )
    assert out.returncode == 0 and "pinned-pinned" in out.stdout
    lines = [x for x in out.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("railvib: note: the compilation cache"), out.stderr


@pytest.mark.slow
def test_console_script_runs_and_fills_the_cache(tmp_path):
    """As a user runs it (a fresh process, the cache on): the compiled programs land in
    $XDG_CACHE_HOME/railvib-jax/jax."""
    env = {k: v for k, v in os.environ.items() if k != "RAILVIB_NO_CACHE"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    out = subprocess.run(
        [sys.executable, "-m", "optimise.cli", "targets"], capture_output=True, text=True, check=True, env=env
    )
    assert "pinned-pinned" in out.stdout
    assert any((tmp_path / "railvib-jax" / "jax").iterdir())


def test_a_traced_refusal_reaches_the_command_line_as_its_message():
    """A check of a traced value (``equinox.error_if``) raises through a host callback, whose
    error text wraps the library's message in a traceback and equinox's advice: the command line
    prints the message alone, and passes other runtime errors on (``traced_refusal`` is None)."""
    import jax

    import railvib_jax as rv

    with pytest.raises(RuntimeError) as info:
        jax.block_until_ready(jax.jit(lambda w: rv.receptance(rv.tracks.table1(), 0.0, 0.0, w))(1e9))
    assert "Traceback" in str(info.value)
    message = cli.traced_refusal(info.value)
    assert message.startswith("receptance: omega is not finite or is above the validated range")
    assert "\n" not in message and "Traceback" not in message and "equinox" not in message
    assert cli.traced_refusal(RuntimeError("RESOURCE_EXHAUSTED: out of memory")) is None
