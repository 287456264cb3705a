# Agent B's network (SPEC section 4), sized for speed on a 2-core CPU (docs/decisions.md).
kernel_px: 4       # retinotopic frame: the convolution's kernel and stride, px of the patch: 4x4 tiles of 16x16
channels: 16       # output channels of the first layer, per tile (a board cell, or a patch tile)
hidden: 128        # units of the glimpse + location code fed to the memory
memory: 64         # LSTM hidden units
memory_norm: true  # the heads read the LSTM output through a LayerNorm (docs/decisions.md, "Learning")
view: glimpse      # the encoder reads the glimpse (SPEC); board: every cell's type, one-hot (ablation: nothing hidden)
frame: spatiotopic # the patches laid onto the board's cells (docs/decisions.md, "Learning"); retinotopic: as on the retina
gaze: learned      # the gaze head chooses; centre: gaze pinned at the centre cell (ablation: no eye movements)
conditioned: false # true: the network is told each episode's drawn parameters, normalised over the prior (experiment=amortized)
told_heads: false  # true (with conditioned; experiment=amortized): the heads read the told values as well, added after the memory's LayerNorm
told_memory: false # true (with conditioned): an episode's LSTM memory starts from the told values instead of zeros
