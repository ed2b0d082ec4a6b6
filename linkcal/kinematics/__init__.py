"""Kinematics: transforms, units, named parameters, chains and their files, four-bar closures, sympy models, pose errors."""
