# The run and sweep directories of every app, once: runs/<app>/<date_time>/ and
# multirun/<app>/<date_time>/<job>/ (<app> is its primary config's name). <job> is named by the
# job's overrides (experiment-smoke_seed-0; cogmodel/rundir.py's job_dir), not by its number, so
# a sweep rerun into its directory, narrowed or widened, finds each job's own directory again.
# An app that writes elsewhere (evaluate, fit) sets hydra.run.dir in its own primary config.
run:
  dir: runs/${hydra.job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: multirun/${hydra.job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${cogmodel.job_dir:${hydra.overrides.task}}
job:
  chdir: false
callbacks:
  check:   # every key of the app checked before Hydra writes anything, once (cogmodel/callback.py)
    _target_: cogmodel.callback.CheckConfig
