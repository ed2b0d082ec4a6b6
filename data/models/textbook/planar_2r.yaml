# The two-degree-of-freedom planar manipulator of the thesis's pose-selection simulation
# (thesis 6.4, Figure 6.1): two revolute joints, two links of one unit each (the unit is
# arbitrary: lengths here are in metres), joint zero offsets o1, o2. Four parameters, all
# identifiable from x-y positions.
name: planar-2r
title: Planar two-link manipulator of thesis 6.4
units: {length: m, angle: rad}
bounds: {length: 0.5, angle: 0.5}
joints: [q1, q2]
joint_limits: {q1: [-180 deg, 180 deg], q2: [-180 deg, 180 deg]}
links:
  - {from: 0, to: 1, theta: {joint: q1, offset: o1}, d: 0, a: L1, alpha: 0, beta: 0}
  - {from: 1, to: 2, theta: {joint: q2, offset: o2}, d: 0, a: L2, alpha: 0, beta: 0}
parameters:
  o1: {nominal: 0}
  L1: {nominal: 1}
  o2: {nominal: 0}
  L2: {nominal: 1}
