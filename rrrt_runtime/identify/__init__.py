"""Identification: kinematic calibration of the per-leg geometry from measured platform positions
(spec §11, §13). Above analysis (it reuses the accuracy module's closure and sensitivity), below
export, present and the CLI."""
