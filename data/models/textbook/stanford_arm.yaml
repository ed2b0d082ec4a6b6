# Stanford arm, standard DH parameters (Spong, Hutchinson and Vidyasagar, Robot Modeling and
# Control, Table 3.4; lengths in metres). Joint 3 is prismatic. Joint axes 3 and 4 are parallel
# (alpha3 = 0): the prismatic row keeps d as its joint variable and adds Hayati's beta, without
# which a tilt of axis 4 about y could not be represented (the model would not be complete).
# Rows have four parameters (joint offset, the other of theta / d, a, alpha; the prismatic row
# also beta), plus six-parameter world and tool transforms: 37 parameters, of which thesis
# eq. 2.1 gives 4R + 2P + 6 = 28 identifiable.
name: stanford-arm
title: Stanford arm (standard DH, one prismatic joint)
units: {length: m, angle: rad}
bounds: {length: 5 mm, angle: 0.01 rad}
joints: [q1, q2, q3, q4, q5, q6]
joint_limits: {q1: [-170 deg, 170 deg], q2: [-100 deg, 100 deg], q3: [0.3, 0.9],
               q4: [-170 deg, 170 deg], q5: [-100 deg, 100 deg], q6: [-170 deg, 170 deg]}
world_to_base: {x: wx, y: wy, z: wz, rz: wrz, ry: wry, rx: wrx}
links:
  - {from: 0, to: 1, theta: {joint: q1, offset: o1}, d: d1,                  a: a1, alpha: alpha1, beta: 0}
  - {from: 1, to: 2, theta: {joint: q2, offset: o2}, d: d2,                  a: a2, alpha: alpha2, beta: 0}
  - {from: 2, to: 3, theta: t3,                      d: {joint: q3, offset: o3}, a: a3, alpha: alpha3, beta: beta3}
  - {from: 3, to: 4, theta: {joint: q4, offset: o4}, d: d4,                  a: a4, alpha: alpha4, beta: 0}
  - {from: 4, to: 5, theta: {joint: q5, offset: o5}, d: d5,                  a: a5, alpha: alpha5, beta: 0}
  - {from: 5, to: 6, theta: {joint: q6, offset: o6}, d: d6,                  a: a6, alpha: alpha6, beta: 0}
tool: {x: tx, y: ty, z: tz, rz: trz, ry: try, rx: trx}
parameters:
  wx: {nominal: 0}
  wy: {nominal: 0}
  wz: {nominal: 0.5}
  wrz: {nominal: 0}
  wry: {nominal: 0}
  wrx: {nominal: 0}
  o1: {nominal: 0}
  d1: {nominal: 0}
  a1: {nominal: 0}
  alpha1: {nominal: -90 deg}
  o2: {nominal: 0}
  d2: {nominal: 0.154}
  a2: {nominal: 0}
  alpha2: {nominal: 90 deg}
  t3: {nominal: 0}
  o3: {nominal: 0}
  a3: {nominal: 0}
  alpha3: {nominal: 0}
  beta3: {nominal: 0}
  o4: {nominal: 0}
  d4: {nominal: 0}
  a4: {nominal: 0}
  alpha4: {nominal: -90 deg}
  o5: {nominal: 0}
  d5: {nominal: 0}
  a5: {nominal: 0}
  alpha5: {nominal: 90 deg}
  o6: {nominal: 0}
  d6: {nominal: 0.263}
  a6: {nominal: 0}
  alpha6: {nominal: 0}
  tx: {nominal: 0}
  ty: {nominal: 0}
  tz: {nominal: 0.05}
  trz: {nominal: 0}
  try: {nominal: 0}
  trx: {nominal: 0}
