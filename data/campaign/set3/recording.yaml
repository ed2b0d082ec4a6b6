# Settings of this recording that the logs do not carry (format: data/README.md).
encoder_rate_hz: 100.0
tracker_frame_rate_hz: 20.0
counts_per_revolution:
  J1: 1072000
  J2: 1072000
  J4: 6400
  J5: 800
end_effector_tool: end_effector
reference_tool: f200i
