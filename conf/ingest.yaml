# python -m cogmodel.ingest csv=<file> [overrides]: per-step gaze and moves from a CSV (an eye
# tracker's fixations mapped to game steps, say) replayed through the engine into targets.
defaults:
  - hydra: default     # conf/hydra/default.yaml; the run directory is set below
  - env: stag_hunt     # the game the person played
  - cog: human         # the eyes the gaze costs are counted with
  - override hydra/job_logging: disabled   # writes no log: the sessions are the only output
  - _self_

csv: ???               # the CSV file (docs/play.md, "Data from elsewhere")
out: play              # sessions go to <out>/<participant>/<session>/, as the play app's
seed: 1000000000       # episode j is replayed on the board seeded seed + j (the play app's play.seed)

hydra:
  run:
    dir: ${out}
  output_subdir: null
  job:
    name: ingest
