# Agent B's network (SPEC section 4), sized for speed on a 2-core CPU (docs/decisions.md).
channels: 16       # output channels of the first layer, per board cell
hidden: 128        # units of the glimpse + location code fed to the memory
memory: 64         # LSTM hidden units
memory_norm: true  # the heads read the LSTM output through a LayerNorm (docs/decisions.md, "Learning")
view: glimpse      # the encoder reads the glimpse, its patches laid onto the board's cells (SPEC); board: every cell's type, one-hot (ablation: nothing hidden)
gaze: learned      # the gaze head chooses; centre: gaze pinned at the centre cell (ablation: no eye movements)
conditioned: false # true: the network is told each episode's drawn parameters, normalised over the prior (experiment=amortized)
told: false        # true (with conditioned; experiment=amortized): the heads read the told values as well, and PPO divides each step's advantages by their size at its told values and weights its gaze entropy by that size (train/ppo.py)
