# @package _global_
# (e) Nothing hidden: the LSTM's encoder reads every cell's type (one-hot) instead of the glimpse.
agent:
  view: board
