# The run and sweep directories of every app, once: runs/<app>/<date_time>/ and
# multirun/<app>/<date_time>/<job number>/ (<app> is its primary config's name). An app that
# writes elsewhere (evaluate, fit) sets hydra.run.dir in its own primary config.
run:
  dir: runs/${hydra.job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: multirun/${hydra.job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
callbacks:
  check:   # every key of the app checked before Hydra writes anything, once (cogmodel/callback.py)
    _target_: cogmodel.callback.CheckConfig
