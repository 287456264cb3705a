# @package _global_
# (b) The default config, unchanged: the reference the other ablations are read against.
