# Generated from cogmodel/config.py (TrainConfig) by `python -m cogmodel.groups`:
# change a default, a range or a meaning there, not here.
# PPO and the run around it (the model, section 4; cogmodel/train/loop.py).
total_steps: 5000000  # steps: env steps, all games together (experiment=paper: 17M)
num_envs: 256  # games: games stepped together
rollout_steps: 8  # steps: steps per game between updates (2,048 steps per update)
lr: 0.001  # Adam's step size at the start
anneal_lr: true  # the step size falls linearly to 0 at the last update
gamma: 0.99  # discount per step
gae_lambda: 0.95  # GAE's lambda
clip: 0.1  # ratio clip of the surrogate (and of the value change, if clip_value_loss)
clip_value_loss: true  # clip the value function's change as PPO's ratio
ent_coef: 0.03  # weight of the move head's entropy bonus
gaze_ent_coef: 0.01  # weight of the gaze head's entropy bonus (at the first update)
anneal_gaze_ent: false  # the gaze entropy bonus falls linearly to 0 at the last update, as anneal_lr's step size
vf_coef: 0.5  # weight of the value loss
intent_coef: 0.5  # weight of the intent head's cross-entropy against A's drawn policy
max_grad_norm: 0.5  # gradient norm clip
epochs: 4  # passes over each rollout
minibatches: 4  # minibatches per pass, each of whole episode segments
norm_adv: true  # advantages normalised per minibatch
eval_every: 100  # updates: updates between evaluations (and one after the last)
eval_episodes: 1000  # episodes: episodes per evaluation, for each of the greedy and the sampled policy
eval_seed: 1000000000  # evaluation game i is seeded eval_seed + i in every run (common games across runs)
checkpoint_every: 25  # updates: updates between checkpoints
threads: 1  # threads: torch CPU threads (one measured faster than two at the default config)
device: cpu  # torch device of the games, the glimpse, the network and PPO: cpu, cuda, or auto (cuda where torch sees one, else cpu); one this machine lacks is refused before any work
resume: false  # continue the run directory's last checkpoint
init: null  # a finished run whose final network this run starts from (fine-tuning; experiment=finetune): the same network, told the same parameters on the same scale; null: a fresh network
progress: true  # progress bar on stderr
tensorboard: true  # TensorBoard scalars in <run>/tb/ beside the Parquet tables
