"""The robot and its model: robot descriptions, assembled CasADi functions, kinematics, dynamics,
drives, energy and trajectories."""
