"""ZMP trajectory planning (PAPER.md section 2): support polygon, ZMP fit, LIPM."""
