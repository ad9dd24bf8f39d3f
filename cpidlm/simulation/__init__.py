"""Closed-loop platoon simulation over whole recordings (paper 002, Fig. 10):
:mod:`~cpidlm.simulation.closed_loop`, figures, and the ``simulate.py`` command."""
