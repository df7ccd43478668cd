"""The floor: errors, defaults, tolerances and file handling, imported by every layer."""
