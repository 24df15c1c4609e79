"""Nonlinear discrete-segment simulator."""
