# Generated from cogmodel/config.py (CogConfig) by `python -m cogmodel.groups`:
# change a default, a range or a meaning there, not here.
# Agent B's eyes (the model, sections 2 and 3): the cognitive parameters a researcher sweeps and fits.
rho_ocular: 0.01  # deg/deg: ocular motor noise: landing s.d. per axis = rho_ocular x saccade amplitude
saccade_ms_per_deg: 2.7  # ms/deg: saccade duration = saccade_ms_per_deg x amplitude + saccade_ms_intercept
saccade_ms_intercept: 37.0  # ms: saccade duration at zero amplitude
fixation_ms: 200.0  # ms: duration of every fixation, paid every step
gaze_cost_weight: 0.1  # reward/s: gaze cost per step = weight x (saccade_ms + fixation_ms) / 1000
patch_px: 16  # px: side of every reduced glimpse patch
n_scales: 4  # patches in the pyramid
scale_factor: 2  # patch i covers patch_px x scale_factor**i image px
rho_smear: 0.3  # px of the reduced patch: peripheral smearing: blur sigma of patch i = rho_smear x 2**i (with acuity=pyramid)
acuity: pyramid  # how resolution falls away from the gaze: pyramid (each patch blurred at rho_smear x 2**i) or eccentricity (each px blurred by its eccentricity, Geisler & Perry 1998, at half_res_deg)
half_res_deg: 2.3  # deg: with acuity=eccentricity: the eccentricity at which resolution halves (Geisler & Perry's e2)
