"""Analyses of a robot: workspace, structure (loads, stiffness), accuracy, forward dynamics, sizing."""
