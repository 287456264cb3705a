# The prior over cognitive parameters that training draws per game at each reset:
# python -m cogmodel.train prior=default. Each entry is {dist: fixed} (the cog / env.partner_mix
# value), {dist: uniform, low, high} or {dist: log_uniform, low, high} (uniform in log, low > 0),
# in the parameter's own unit; a uniform or log_uniform entry may add edges: w, the probability
# that a draw is one of its two bounds (half each). A parameter left out is fixed at its cog value.
# edges 0.5 on every varied parameter: a quarter of the games at each bound, so the corners of the
# prior are trained, not only extrapolated (docs/decisions.md, "The amortized agent").
rho_ocular:            # landing s.d. per degree of saccade amplitude (deg/deg)
  dist: uniform
  low: 0.0
  high: 0.1
  edges: 0.5
rho_smear:             # blur sigma of patch i = rho_smear * 2**i (px of the reduced patch)
  dist: uniform
  low: 0.0
  high: 1.0
  edges: 0.5
fixation_ms:           # duration of every fixation (ms)
  dist: uniform
  low: 100.0
  high: 400.0
  edges: 0.5
p_stag:                # probability that A hunts the stag (the rest: A forages); env.partner_mix must name both
  dist: uniform
  low: 0.5
  high: 1.0
  edges: 0.5
gaze_cost_weight:
  dist: fixed
saccade_ms_per_deg:
  dist: fixed
saccade_ms_intercept:
  dist: fixed
