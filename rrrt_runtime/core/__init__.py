"""The floor: errors, defaults, tolerances, file handling and progress reports, imported by every layer."""
