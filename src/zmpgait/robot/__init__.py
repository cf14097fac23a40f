"""Stage 1, the robot: the ERS-7's description (dimensions, joint limits,
servo, sensors), its MJCF, and its kinematics (forward and inverse, the
centre of mass, the body pose).

Owns: what the robot *is*. May import: ``zmpgait.errors``, ``zmpgait.io``.
"""
