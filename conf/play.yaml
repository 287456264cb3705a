# python -m cogmodel.play [overrides]: people play B through B's eyes in the browser (cogmodel/play/).
defaults:
  - hydra: default     # conf/hydra/default.yaml; the run directory is set below
  - env: stag_hunt
  - cog: human
  - play: lab          # the server and the sessions (conf/play/lab.yaml)
  - _self_

threads: 1             # torch CPU threads: each step is one small game

hydra:
  run:
    dir: ${play.root}  # the server's log, play.log, beside the sessions it serves
  output_subdir: null
  job:
    name: play
