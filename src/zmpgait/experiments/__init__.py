"""Stage 7, the paper's experiments (docs/method.md section 4), one run
folder each, plus one walk end to end (``walk``) and the robot's calibration
against published walks (``calibrate``).

Each experiment writes its data first (JSON, NPZ) and draws its figures from
those files (``figures``). May import: every stage below.
"""
