"""nldob beside a running robot: joint states in, estimates out, over a pluggable transport.

- :mod:`nldob.live.wire`: ROS 2's wire format on Zenoh (rmw_zenoh's keys, attachment, liveliness
  tokens, RIHS01 type hashes, CDR), pure Python;
- :mod:`nldob.live.transport`: where samples come from and estimates go (in process, plain Zenoh keys,
  rmw_zenoh-compatible); only :mod:`nldob.live.zenoh_transport` imports ``zenoh`` (the ``live`` extra);
- :mod:`nldob.live.loop`: the estimator, one sample at a time, with its stated rules for late, repeated
  and missing samples.
"""
