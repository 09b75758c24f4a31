"""``nldob compare`` in its quick mode: the files, and figures that theory predicts for each observer."""

from __future__ import annotations

import argparse
import json
import math

import pytest

from nldob.apps import compare


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """One quick run through the command's entry point; its JSON."""
    out = tmp_path_factory.mktemp("compare")
    assert compare.run(argparse.Namespace(out=str(out), bandwidth=5.0, quick=True, quiet=True)) == 0
    for name in ("compare.md", "compare.json", "compare.png"):
        assert (out / name).stat().st_size > 0
    return json.loads((out / "compare.json").read_text())


@pytest.mark.slow
def test_ramp_lags_follow_each_observers_model(result):
    """Ramp lag: 1/omega for the momentum observer (1 %), ~0 for higher order (< 0.1 ms), l1/wn^2 for Kalman.

    The Kalman filter's is l1/wn^2 of its closed-form steady state (kalman.rate_for_bandwidth): sqrt(2)/omega
    without torque noise, less with it, never 2/omega; 15 % below sqrt(2)/omega allowed for the joints'
    coupling and the time-varying inertia that the closed form neglects.
    """
    rows = {row["observer"]: row for row in result["rows"]}
    omega = 2 * math.pi * 5.0
    assert rows["momentum"]["ramp_lag_ms"] == pytest.approx(1e3 / omega, rel=0.01)
    for name in ("higher_order 2", "higher_order 3"):
        assert abs(rows[name]["ramp_lag_ms"]) < 0.1
    assert 1e3 * math.sqrt(2) / omega * 0.85 < rows["kalman"]["ramp_lag_ms"] < 1e3 * 2 / omega
    assert all(row["update_aba"] > 0 and row["noise_rms_nm"] > 0 for row in result["rows"])


def test_the_parser_registers_compare():
    """add_parser adds 'compare' with --out, --bandwidth, --quick and run as its function."""
    parser = argparse.ArgumentParser()
    compare.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["compare", "--out", "x", "--quick"])
    assert args.func is compare.run and args.bandwidth == 5.0 and args.quick
