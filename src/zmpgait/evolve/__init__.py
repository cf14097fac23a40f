"""Gait evolution (PAPER.md section 3): genome, elitist GA, evaluation, runs."""
