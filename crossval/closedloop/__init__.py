"""Closed loop across models: the same controller and sensors in every model.

* :mod:`~crossval.closedloop.sensors`: encoders, a body-mounted IMU, a tracker; optional seeded
  noise.
* :mod:`~crossval.closedloop.controllers`: the controller interface; the heading-and-speed and
  the point-to-point reference controllers (centre-of-mass shift by the pendulums).
* :mod:`~crossval.closedloop.loop`: the one driver (zero-order hold at the control rate).
* :mod:`~crossval.closedloop.plants`: the Lagrangian's plant; engines make theirs with
  ``closed_loop_plant(q0, qd0)``.
* :mod:`~crossval.closedloop.scenarios`: the closed-loop scenarios and their runs.
* :mod:`~crossval.closedloop.compare`: agreement with the exact model, tracking error.
"""
