"""Stage 2, the simulation: the world (carpet, sticks), the model of robot
plus world, the trial runner (MuJoCo's C rollout, or one MuJoCo Warp batch),
the trace a trial returns, domain randomisation and the identified constants
(calibration) it draws from.

Owns: turning joint targets into a simulated trial. May import: robot, io,
errors. Knows nothing of gaits: a trial takes any :class:`~zmpgait.sim.trial.Planner`.
"""
