# True linkage of linkcal's digital twin for this measurement set (model-4 structure).
# The calibration never reads this file; the book compares identified parameters with it.
# Held (dependent) parameters are nominal; 'source' gives each true value's deviation.
# Written by: linkcal campaign --out data/campaign --seed 2009   (seed 2009, linkcal 0.1.0)
name: "twin-truth"
title: "True linkage of the digital twin"
units: {length: mm, angle: deg}   # units of bare numbers below
joints: [J1, J2, J4, J5]
joint_limits: {J1: [-28 deg, 28 deg], J2: [-29 deg, 45 deg], J4: [-35 deg, 35 deg], J5: [-103 deg, 103 deg]}
world_to_base: {x: X, y: Y, z: Z, rz: Rz, ry: Ry, rx: Rx}
links:
  - {from: "0", to: "1", theta: {joint: J1, offset: delta1}, d: 0, a: 0, alpha: alpha0, beta: beta0}
  - {from: "1", to: "2", theta: 0, d: d1, a: a1, alpha: 90, beta: 0}
  - {from: "2", to: "3", theta: {joint: J2, offset: delta2}, d: 0, a: a2, alpha: 0, beta: 0}
  - {from: "3", to: "4", theta: {closure: fourbar}, d: d3, a: a3, alpha: -90, beta: 0}
  - {from: "4", to: "5", theta: 0, d: d4, a: 0, alpha: 0, beta: 0}
  - {from: "5", to: "6", theta: 0, d: 0, a: 0, alpha: alpha5, beta: beta5}
  - {from: "6", to: "7", theta: {joint: J4, offset: delta4}, d: 0, a: a6, alpha: alpha6, beta: beta6}
  - {from: "7", to: "8", theta: {joint: J5, offset: delta5}, d: 0, a: a7, alpha: alpha7, beta: beta7}
tool: identity
closures:
  fourbar: {type: fourbar, crank_joint: J2, drives: "J3", ground: L1, crank: a2, coupler: L3, follower: L4, ground_angle: 90, branch: open}
markers:   # tracker tool markers in the tool frame, mm
  A: [0, -24.5, 0]
  B: [-34.231, -24.5, -84.272]
  C: [-118.57, -24.5, 118.569]
parameters:
  X: {nominal: -607.77 mm, bound: 20 mm, held: false, source: "truth: nominal - 3.9 mm"}
  Y: {nominal: -290 mm, bound: 20 mm, held: true, source: "reconstructed"}
  Z: {nominal: -871.83 mm, bound: 20 mm, held: false, source: "truth: nominal - 5.6 mm"}
  Rx: {nominal: -84.49 deg, bound: 0.2 rad, held: false, source: "truth: nominal - 1.8 deg"}
  Ry: {nominal: 0 deg, bound: 0.2 rad, held: true, source: "reconstructed"}
  Rz: {nominal: -1.49 deg, bound: 0.2 rad, held: false, source: "truth: nominal - 1.15 deg"}
  delta1: {nominal: 0.28 deg, bound: 0.1 rad, held: false, source: "truth: nominal + 0.28 deg"}
  alpha0: {nominal: 0.3 deg, bound: 0.1 rad, held: false, source: "truth: nominal + 0.3 deg"}
  beta0: {nominal: 0 deg, bound: 0.1 rad, held: true, source: "Table 7.4"}
  d1: {nominal: 0 mm, bound: 10 mm, held: true, source: "reconstructed"}
  a1: {nominal: 0 mm, bound: 10 mm, held: true, source: "reconstructed"}
  delta2: {nominal: -1.3 deg, bound: 0.1 rad, held: false, source: "truth: nominal - 1.3 deg"}
  a2: {nominal: 607.1 mm, bound: 10 mm, held: false, source: "truth: nominal - 0.8 mm"}
  d3: {nominal: 0.6 mm, bound: 10 mm, held: false, source: "truth: nominal + 0.6 mm"}
  a3: {nominal: -0.4 mm, bound: 10 mm, held: false, source: "truth: nominal - 0.4 mm"}
  d4: {nominal: -103.95 mm, bound: 10 mm, held: false, source: "truth: nominal + 0.9 mm"}
  alpha5: {nominal: 0.5 deg, bound: 0.1 rad, held: false, source: "truth: nominal + 0.5 deg"}
  beta5: {nominal: 0.3 deg, bound: 0.1 rad, held: false, source: "truth: nominal + 0.3 deg"}
  delta4: {nominal: -1.3 deg, bound: 0.1 rad, held: false, source: "truth: nominal - 1.3 deg"}
  a6: {nominal: 483.95 mm, bound: 10 mm, held: false, source: "truth: nominal + 1.2 mm"}
  alpha6: {nominal: 0.1 deg, bound: 0.1 rad, held: false, source: "truth: nominal + 0.1 deg"}
  beta6: {nominal: 0.27 deg, bound: 0.1 rad, held: false, source: "truth: nominal + 0.27 deg"}
  delta5: {nominal: -1.65 deg, bound: 0.1 rad, held: false, source: "truth: nominal - 1.65 deg"}
  a7: {nominal: 118.9 mm, bound: 10 mm, held: false, source: "truth: nominal + 0.3 mm"}
  alpha7: {nominal: -0.16 deg, bound: 0.1 rad, held: false, source: "truth: nominal - 0.16 deg"}
  beta7: {nominal: 0.36 deg, bound: 0.1 rad, held: false, source: "truth: nominal + 0.36 deg"}
  L1: {nominal: 209.7 mm, bound: 10 mm, held: true, source: "Table 7.6"}
  L3: {nominal: 210.4 mm, bound: 10 mm, held: false, source: "truth: nominal + 0.7 mm"}
  L4: {nominal: 607.4 mm, bound: 10 mm, held: false, source: "truth: nominal - 0.5 mm"}
