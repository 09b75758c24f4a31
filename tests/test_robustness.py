"""Robustness of the core's public functions: bad input, long runs, determinism, independence."""

from __future__ import annotations

import warnings

import numpy as np

import nldob


def test_random_configuration_of_a_free_flyer_warns_nothing():
    """A free flyer's +-float-max position limits give no overflow warning and a finite configuration."""
    robot = nldob.load_robot("solo12", floating_base=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = robot.random_configuration(np.random.default_rng(0))
    assert np.isfinite(q).all() and abs(np.linalg.norm(q[3:7]) - 1.0) < 1e-12
