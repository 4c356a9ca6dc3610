"""Figures of a run: reach sets per edge, the DFA, trajectories."""
