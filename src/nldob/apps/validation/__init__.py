"""Trust: cross-validation against MuJoCo, sensor-noise / model-error / gain studies and their report.

- :mod:`nldob.apps.validation.mujoco_robot`: the same URDF compiled by MuJoCo (the
  optional ``validate`` extra), its dynamics terms and the map between MuJoCo's
  coordinates and Pinocchio's;
- :mod:`nldob.apps.validation.mujoco_sim`: a MuJoCo run under a controller and a
  known push, with the true external torque from MuJoCo's own Jacobian;
- :mod:`nldob.apps.validation.ideal`: the continuous-time observer responses the
  discrete observers should reproduce;
- :mod:`nldob.apps.validation.crosscheck`: the cross-validation scenarios (robot,
  controller, push) and their error figures;
- :mod:`nldob.apps.validation.studies`: sensor noise, model error and gain choice;
- :mod:`nldob.apps.validation.report`: ``nldob validate``, markdown + PNG + JSON;
- :mod:`nldob.apps.validation.real_data`: ``nldob validate real``, the study on public real recordings
  (KUKA LWR4+, Franka Panda), markdown + JSON.

MuJoCo is imported only when a :class:`~nldob.apps.validation.mujoco_robot.MujocoRobot` is built
(:func:`~nldob.apps.validation.mujoco_robot.import_mujoco`): it is an optional dependency.
"""
