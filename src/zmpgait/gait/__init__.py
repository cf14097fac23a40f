"""Stage 4, gaits: the gait parameters (units, bounds), presets and the
published walks, the paw loci, and the planners that turn a gait into joint
targets (kinematic trot, ZMP-planned trot); the heading controller that steers
a trial.

Owns: what a gait is and how it is planned. May import: zmp, sim, robot, io, errors.
"""
