"""zmpgait: ZMP-planned, GA-evolved trot gaits for a simulated Sony AIBO ERS-7."""

__version__ = "0.3.0"
