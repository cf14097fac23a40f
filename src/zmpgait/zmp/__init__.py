"""Stage 3, ZMP maths (docs/method.md section 2): support polygons, the
least-squares ZMP curve, the linear inverted pendulum, tracking of a planned
CoM. Pure geometry and dynamics on arrays.

May import: nothing of the project but ``zmpgait.errors``.
"""
