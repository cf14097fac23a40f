"""Stage 8, benchmarks: throughput against bare ``mj_step`` loops, the main
job's phases, Ray's node scaling. Measures the stages below; changes nothing.

May import: experiments and every stage below.
"""
