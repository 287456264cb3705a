# Generated from cogmodel/config.py (AgentConfig) by `python -m cogmodel.groups`:
# change a default, a range or a meaning there, not here.
# Agent B's network (the model, section 4; cogmodel/agent/model.py), sized for speed on a 2-core CPU.
channels: 16  # output channels of the first layer, per board cell
hidden: 128  # units of the glimpse + location code fed to the memory
memory: 64  # LSTM hidden units
view: glimpse  # what the encoder reads: the glimpse, its patches laid onto the board's cells, or every cell's type one-hot (board: an ablation, nothing hidden)
gaze: learned  # the gaze head chooses, or the gaze is pinned at the centre cell (centre: an ablation, no eye movements)
memory_norm: true  # the heads read the LSTM's output through a LayerNorm
conditioned: false  # told each episode's drawn parameters, normalised over the prior: an amortized agent (experiment=amortized)
told: false  # the heads read the told values too, beside the memory, and PPO scales each game's advantages, and weights its gaze entropy bonus, by the advantages' size at its told values (experiment=amortized)
