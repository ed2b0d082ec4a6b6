# Small CI parameters per chapter for the golden notebooks (make golden); names and types are
# checked against each chapter's parameters cell.
03_modelling:
  n_configurations: 2
  n_sweep: 41
04_parameter_selection:
  n_poses: 40
  n_steps: 9
