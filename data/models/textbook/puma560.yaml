# PUMA 560, standard DH parameters (Corke, Robotics, Vision and Control; lengths in metres).
# Joints 2 and 3 are parallel, so the row between them uses Hayati's beta instead of d
# (thesis 2.2.1). Every row has four calibration parameters (joint offset o, d or beta, a,
# alpha); with six-parameter world and tool transforms the chain has 36 parameters, of which
# thesis eq. 2.1 says 4R + 2P + 6 = 30 are identifiable from full-pose measurements.
name: puma560
title: PUMA 560 (standard DH with one Hayati row)
units: {length: m, angle: rad}
bounds: {length: 5 mm, angle: 0.01 rad}
joints: [q1, q2, q3, q4, q5, q6]
joint_limits: {q1: [-160 deg, 160 deg], q2: [-110 deg, 110 deg], q3: [-135 deg, 135 deg],
               q4: [-266 deg, 266 deg], q5: [-100 deg, 100 deg], q6: [-266 deg, 266 deg]}
world_to_base: {x: wx, y: wy, z: wz, rz: wrz, ry: wry, rx: wrx}
links:
  - {from: 0, to: 1, theta: {joint: q1, offset: o1}, d: d1,   a: a1, alpha: alpha1, beta: 0}
  - {from: 1, to: 2, theta: {joint: q2, offset: o2}, d: 0,    a: a2, alpha: alpha2, beta: beta2}
  - {from: 2, to: 3, theta: {joint: q3, offset: o3}, d: d3,   a: a3, alpha: alpha3, beta: 0}
  - {from: 3, to: 4, theta: {joint: q4, offset: o4}, d: d4,   a: a4, alpha: alpha4, beta: 0}
  - {from: 4, to: 5, theta: {joint: q5, offset: o5}, d: d5,   a: a5, alpha: alpha5, beta: 0}
  - {from: 5, to: 6, theta: {joint: q6, offset: o6}, d: d6,   a: a6, alpha: alpha6, beta: 0}
tool: {x: tx, y: ty, z: tz, rz: trz, ry: try, rx: trx}
parameters:
  wx: {nominal: 0}
  wy: {nominal: 0}
  wz: {nominal: 0.6}
  wrz: {nominal: 0}
  wry: {nominal: 0}
  wrx: {nominal: 0}
  o1: {nominal: 0}
  d1: {nominal: 0}
  a1: {nominal: 0}
  alpha1: {nominal: 90 deg}
  o2: {nominal: 0}
  beta2: {nominal: 0}
  a2: {nominal: 0.4318}
  alpha2: {nominal: 0}
  o3: {nominal: 0}
  d3: {nominal: 0.15005}
  a3: {nominal: 0.0203}
  alpha3: {nominal: -90 deg}
  o4: {nominal: 0}
  d4: {nominal: 0.4318}
  a4: {nominal: 0}
  alpha4: {nominal: 90 deg}
  o5: {nominal: 0}
  d5: {nominal: 0}
  a5: {nominal: 0}
  alpha5: {nominal: -90 deg}
  o6: {nominal: 0}
  d6: {nominal: 0}
  a6: {nominal: 0}
  alpha6: {nominal: 0}
  tx: {nominal: 0}
  ty: {nominal: 0}
  tz: {nominal: 0.1}
  trz: {nominal: 0}
  try: {nominal: 0}
  trx: {nominal: 0}
