# linkcal batch book/batch/planar_sweep.yaml   (run from the repository root; format: README.md, "Batch runs")
#
# The 2-DOF planar study of chapter 6 (thesis 6.4) at three noise levels and four seeds: does the
# gain of pose selection over random poses depend on the noise? Twelve runs of the whole chapter
# with the small parameters of tests/golden/parameters.yaml (about half a minute each on one core).
name: planar-noise-sweep
chapter: book/06_pose_selection.md
description: planar study of chapter 6 at three noise levels, four seeds each
parameters:                       # fixed for every run: the chapter's quick settings
  n_trials: 5
  planar_scale: 1.0               # the thesis's numbers of pools
  convention_pools: 500
  sweep_repeats: 8
  sweep_subsets: 4
  twin_pools: 2
  twin_subsets: 2
  quick_bench: true
  full_scaling: false
grid:                             # 3 x 4 = 12 runs
  planar_noise: [0.05, 0.1, 0.2]
  seed: [0, 1, 2, 3]
results:                          # evaluated after the chapter's last cell (link units; % better than random)
  case1_random_verification_rms: study[1].baseline_mean("verification_rms")[0]
  case1_O1_gain_pct: study[1].percentage_change("O1", "verification_rms")[0]
  case1_O3_gain_pct: study[1].percentage_change("O3", "verification_rms")[0]
  case4_random_verification_rms: study[4].baseline_mean("verification_rms")[0]
  case4_O1_gain_pct: study[4].percentage_change("O1", "verification_rms")[0]
  case4_O3_gain_pct: study[4].percentage_change("O3", "verification_rms")[0]
