"""Kinematics: transforms, units, named parameters, chains and their files, four-bar closures, sympy models, and
pose errors (measured minus predicted poses)."""
