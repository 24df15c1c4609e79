"""Validation suite."""
