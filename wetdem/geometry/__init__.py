"""Geometry: analytic wall primitives and domains (box; the split-bottom cell comes later)."""
