# Agent B's network (SPEC section 4), sized for speed on a 2-core CPU (docs/decisions.md).
kernel_px: 4       # the convolution's kernel and stride, px of the glimpse patch: 4x4 tiles of 16x16
channels: 16       # convolution output channels per tile
hidden: 128        # units of the glimpse + location code fed to the memory
memory: 64         # LSTM hidden units
memory_norm: true  # the heads read the LSTM output through a LayerNorm (docs/decisions.md, "Learning")
view: glimpse      # the encoder reads the glimpse (SPEC); board: every cell's type, one-hot (ablation: nothing hidden)
frame: spatiotopic  # each glimpse tile is placed at the board cells it shows; retinotopic: at its place in the patch
gaze: learned      # the gaze head chooses; centre: gaze pinned at the centre cell (ablation: no eye movements)
