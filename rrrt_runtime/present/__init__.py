"""Presentation: text tables, figures, animation and the demo report."""
