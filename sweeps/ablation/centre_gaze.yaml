# @package _global_
# (d) Eye movements disabled: the gaze stays on the cell nearest the image centre all episode.
agent:
  gaze: centre
