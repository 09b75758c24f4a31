"""Regression: drawing a floating-base configuration emits no numpy warning."""

import warnings

import numpy as np

import nldob


def test_floating_base_random_configuration_warns_nothing():
    """The free flyer's +-float-max limits no longer overflow into a RuntimeWarning; the draw is still valid."""
    robot = nldob.load_robot("solo12", floating_base=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = robot.random_configuration(np.random.default_rng(0))
    assert np.isfinite(q).all() and abs(np.linalg.norm(q[3:7]) - 1.0) < 1e-12
