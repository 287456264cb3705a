# Agent B's network (SPEC section 4), sized for speed on a 2-core CPU (docs/decisions.md).
kernel_px: 4     # the convolution's kernel and stride, px of the glimpse patch: 4x4 tiles of 16x16
channels: 16     # convolution output channels per tile
hidden: 128      # units of the glimpse + location code fed to the memory
memory: 64       # LSTM hidden units
