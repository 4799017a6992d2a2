"""The ``railvib`` command line: thin argparse front-end over importable pure functions.

Subcommands:
    railvib targets   the seed paper's validation targets for a track (a_1(0), 2 P |a_1(0)|, f_pp)
    railvib figures   the seed's Figs. 4-13 as PNG + CSV (and a velocity comparison)
"""

from __future__ import annotations

import argparse
import json
import sys

import jax


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2
        self.exit(2, f"railvib: error: {message}\n")


def _positive_float(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not value > 0 or value == float("inf"):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0, got {text!r}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="railvib", description="Vertical rail vibration on discrete sleepers (railvib-jax).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    t = sub.add_parser("targets", help="print the seed paper's validation targets for a track")
    t.add_argument("--track", default="table1", help="preset name or TOML file of Track fields [SI] (default: table1)")
    t.add_argument("--load", type=_positive_float("--load"), default=100e3, help="static wheel load P [N] (default: 100e3)")
    t.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    from railvib_jax.figures import build_parser as figures_parser

    figures_parser(sub.add_parser("figures", help="write the seed's Figs. 4-13 (PNG, CSV) into a folder"))
    return parser


def targets(track, load: float) -> dict:
    """a_0(0), a_1(0) [m/N], 2 P |a_1(0)| [m], the pinned-pinned frequency [Hz] and decay rates."""
    import numpy as np

    import railvib_jax as rv

    a = np.asarray(rv.receptance_coefficients(track, 0.0, 1))
    f_pp = float(rv.pinned_pinned_frequency(track))
    f_decay = np.array([100.0, 250.0, 500.0, 1000.0, 2000.0])
    decay = np.asarray(rv.decay_rate(track, 2 * np.pi * f_decay))
    return {
        "a0_static_m_per_N": float(a[1].real),
        "a1_static_m_per_N": float(a[2].real),
        "a1_over_a0": float(a[2].real / a[1].real),
        "load_N": load,
        "sleeper_passing_amplitude_low_speed_m": float(2 * load * abs(a[2])),
        "pinned_pinned_frequency_hz": f_pp,
        "decay_rate_db_per_m": {f"{f:g} Hz": float(d) for f, d in zip(f_decay, decay)},
        "paper_table1": {"a1_static_m_per_N": -82.5e-12, "sleeper_passing_amplitude_low_speed_m": 16.5e-6, "pinned_pinned_frequency_hz": 927.0},
    }


def _print_targets(result):
    print(f"a_0(0)             = {result['a0_static_m_per_N']:.5e} m/N   (bay-mean static receptance)")
    print(f"a_1(0)             = {result['a1_static_m_per_N']:.5e} m/N   (paper, Table 1: about -82.5e-12 m/N)")
    print(f"a_1(0)/a_0(0)      = {100 * result['a1_over_a0']:.3f} %")
    amp = result["sleeper_passing_amplitude_low_speed_m"]
    print(f"2 P |a_1(0)|       = {amp * 1e6:.3f} um at P = {result['load_N'] / 1e3:g} kN   (paper: 16.5 um at 100 kN)")
    print(f"pinned-pinned f_pp = {result['pinned_pinned_frequency_hz']:.1f} Hz   (paper: about 927 Hz)")
    rates = ", ".join(f"{k}: {v:.2f}" for k, v in result["decay_rate_db_per_m"].items())
    print(f"decay rate [dB/m]  = {rates}")


def main(argv=None) -> int:
    jax.config.update("jax_enable_x64", True)
    parser = build_parser()
    args = parser.parse_args(argv)
    from .tracks_io import load_track

    try:
        if args.command == "figures":
            from railvib_jax.figures import main as figures_main

            argv_f = ["--out", args.out] + (["--no-velocity"] if args.no_velocity else [])
            return figures_main(argv_f)
        if args.command == "targets":
            result = targets(load_track(args.track), args.load)
            if args.json:
                print(json.dumps(result, indent=2))
            else:
                _print_targets(result)
            return 0
    except ValueError as exc:
        print(f"railvib: error: {exc}", file=sys.stderr)
        return 2
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
