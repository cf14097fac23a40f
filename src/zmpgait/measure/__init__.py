"""Stage 5, measurement of a trace: the paper's fitness terms (speed,
direction error, accelerometer change, camera frame loss), falls, the
measured ZMP (centre of pressure) and the forearm's rest, paw clearance.

Owns: everything computed from a trace. May import: gait, zmp, sim, robot, io, errors.
"""
