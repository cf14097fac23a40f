"""Stage 6, gait evolution (docs/method.md section 3): genome, the paper's
elitist GA and the other optimisers, evaluators (serial, threaded, process,
Ray, Warp), the stability check, run folders with checkpoints and resume, and
the learning-curve figure.

May import: measure, gait, zmp, sim, robot, io, errors.
"""
