# PPO (SPEC section 4): CleanRL's Atari LSTM settings, with the game count and rollout length
# chosen for speed on a 2-core CPU (docs/decisions.md).
total_steps: 5000000    # env steps, all games together (experiment=paper: 17M)
num_envs: 256           # games stepped together
rollout_steps: 8        # steps per game between updates: 2,048 steps per update
lr: 1.0e-3              # Adam step size at the start (SPEC starts at 2.5e-4: docs/decisions.md)
anneal_lr: true         # linearly to 0 at the last update
gamma: 0.99
gae_lambda: 0.95
clip: 0.1               # ratio clip of the surrogate (and of the value change, if clip_value_loss)
clip_value_loss: true
ent_coef: 0.03          # weight of the move head's entropy bonus (SPEC: 0.01; 0.03 ends the waiting: docs/decisions.md)
gaze_ent_coef: 0.01     # weight of the gaze head's entropy bonus (SPEC: one weight for both)
vf_coef: 0.5
intent_coef: 0.5        # weight of the intent head's cross-entropy against A's drawn policy
max_grad_norm: 0.5
epochs: 4
minibatches: 4
norm_adv: true          # advantages normalised per minibatch
eval_every: 100         # updates between evaluations (each ~3 s at 1000 episodes); one more after the last
eval_episodes: 1000     # per evaluation, for each of the greedy and the sampled policy
eval_seed: 1000000000   # evaluation game i is seeded eval_seed + i in every run (common games across runs)
checkpoint_every: 25    # updates between checkpoints
threads: 1              # torch CPU threads: one measured faster than two at the default config (docs/decisions.md, "Throughput")
resume: false           # true: continue the run directory's last checkpoint
progress: true          # progress bar on stderr
tensorboard: true       # TensorBoard scalars in <run>/tb/ beside the Parquet tables (cogmodel/train/scalars.py)
