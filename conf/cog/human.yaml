# Agent B's eyes (SPEC sections 2 and 3): the cognitive parameters a researcher sweeps and fits.
rho_ocular: 0.01            # ocular motor noise: landing s.d. per axis = rho_ocular * amplitude (deg)
saccade_ms_per_deg: 2.7     # saccade duration (ms) = saccade_ms_per_deg * amplitude (deg) + saccade_ms_intercept
saccade_ms_intercept: 37.0
fixation_ms: 200.0          # duration of every fixation (ms)
gaze_cost_weight: 0.1       # gaze cost per step = weight * (saccade_ms + fixation_ms) / 1000
patch_px: 16                # side (px) of every reduced glimpse patch
n_scales: 4                 # patches in the pyramid
scale_factor: 2             # patch i covers patch_px * scale_factor**i image px
rho_smear: 0.3              # peripheral smearing: blur sigma of patch i = rho_smear * 2**i (px of the reduced patch)
