"""Identification of a robot's dynamics and payload from contact-free logs.

- :mod:`~nldob.inertial`: a body's ten inertial parameters,
  their physical consistency (the pseudo-inertia matrix);
- :mod:`~nldob.payload`: a rigid payload at a frame
  (:meth:`nldob.RobotModel.with_payload`);
- :mod:`~nldob.identification.regressor`: Pinocchio's joint-torque regressor
  and the identifiable base parameters;
- :mod:`~nldob.fit_samples`: logs turned into filtered samples of
  (q, v, a, tau);
- :mod:`~nldob.identification.fit`: the physically consistent, regularized
  least-squares fit with joint friction;
- :mod:`~nldob.identification.identify`: :func:`~nldob.identification.identify.identify_dynamics`;
- :mod:`~nldob.identification.urdf`: the identified URDF;
- :mod:`~nldob.identification.excitation`: Fourier-series excitation trajectories.

This package's ``__init__`` imports nothing, so that :mod:`nldob.model` can
use :mod:`~nldob.payload` (which needs only Pinocchio).
"""
