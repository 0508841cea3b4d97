"""Simulation: scenarios and truth, the radar equation, raw FMCW cube synthesis, campaigns."""
