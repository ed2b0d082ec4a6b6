# The synthetic measurement campaign of linkcal's digital twin (linkcal/thesis/campaign.py).
# Regenerate it with the command below (from the repository root); the files come out
# identical. The error sources and their units are documented in data/README.md.
command: linkcal campaign --out data/campaign --seed 2009
seed: 2009
linkcal_version: 0.1.0
config:
  sets:
  - set1
  - set2
  - set3
  start_clock_s: 36000
  motion:
    duration_s: 448.0
    centre_deg:
      J1: 0.0
      J2: 8.0
      J4: 0.0
      pitch: 0.0
    half_range_deg:
      J1: 28.0
      J2: 37.0
      J4: 35.0
    pitch_half_range_deg: 40.0
    period_s:
    - 55.0
    - 330.0
    components: 6
  encoders:
    rate_hz: 100.0
  tracker:
    frame_rate_hz: 20.0
    read_fraction:
    - 0.35
    - 0.95
    load_period_s:
    - 4.0
    - 60.0
    fit: lstsq
  reference:
    position_mm:
    - 820.0
    - -300.0
    - -1150.0
    euler_zyx_deg:
    - 90.0
    - 0.0
    - -90.0
  lines:
    enabled: true
    length_mm: 300.0
    speed_mm_s: 8.0
    path_error_mm:
      x: 0.13
      y: 0.24
      z: 0.03
    spike_rate:
      x: 0.0
      y: 0.02
      z: 0.0
    spike_mm: 0.6
  model_error:
    enabled: true
    scale: 1.0
    model: 4
    deviations:
      X: -3.9 mm
      Z: -5.6 mm
      Rx: -1.8 deg
      Rz: -1.15 deg
      a2: -0.8 mm
      d3: 0.6 mm
      a3: -0.4 mm
      d4: 0.9 mm
      a6: 1.2 mm
      a7: 0.3 mm
      alpha0: 0.3 deg
      alpha5: 0.5 deg
      beta5: 0.3 deg
      alpha6: 0.1 deg
      beta6: 0.27 deg
      alpha7: -0.16 deg
      beta7: 0.36 deg
      L3: 0.7 mm
      L4: -0.5 mm
  encoder_offsets:
    enabled: true
    scale: 1.0
    offsets_deg:
      J1: 0.28
      J2: -1.3
      J4: -1.3
      J5: -1.65
  quantisation:
    enabled: true
    scale: 1.0
    counts_per_revolution:
      J1: 1072000
      J2: 1072000
      J4: 6400
      J5: 800
  backlash:
    enabled: true
    scale: 1.0
    half_width_deg:
      J1: 0.5
      J2: 0.5
      J4: 0.25
      J5: 0.25
    preload_reduction:
      J1: 0.5
      J2: 0.5
      J4: 0.0
      J5: 0.0
  tracker_accuracy:
    enabled: true
    scale: 1.0
    rms_mm: 0.35
    wavelength_mm:
    - 250.0
    - 1000.0
    waves: 150
    depth_ratio: 2.0
  tracker_jitter:
    enabled: true
    scale: 1.0
    rms_mm: 0.055
    depth_ratio: 2.0
  tool_geometry:
    enabled: true
    scale: 1.0
    fit_residual_mm: 0.19
  bad_frames:
    enabled: true
    scale: 1.0
    rate: 0.1
    shift_mm:
    - 0.5
    - 3.5
  outliers:
    enabled: true
    scale: 1.0
    rate: 0.02
    angle_deg:
    - 15.0
    - 45.0
  dropouts:
    enabled: true
    scale: 1.0
    rate: 0.004
    mean_duration_s: 1.5
  out_of_volume:
    enabled: true
    scale: 1.0
    lower_mm:
    - -500.0
    - -850.0
    - -1600.0
    upper_mm:
    - 1200.0
    - 400.0
    - -250.0
  sync:
    enabled: true
    scale: 1.0
    clock_offset_s: -0.3
    latency_s: 0.04
    latency_jitter_s: 0.005
  link_compliance:
    enabled: true
    scale: 1.0
    rms_deg: 2.3
    wavelength_deg:
    - 20.0
    - 80.0
    waves: 40
    pivot_mm:
    - 0.0
    - 0.0
    - 0.0
