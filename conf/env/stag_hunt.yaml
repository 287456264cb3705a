# Generated from cogmodel/config.py (EnvConfig) by `python -m cogmodel.groups`:
# change a default, a range or a meaning there, not here.
# The game (the model, section 1) and its display (section 2).
width: 5  # cells: board width
height: 5  # cells: board height
n_plants: 2  # plants on the board
max_steps: 30  # steps: T: the episode ends after this many steps at the latest (a terminal, not a truncation)
cell_px: 32  # px: side of a cell; the state image is (cell_px x height) x (cell_px x width) x 3
deg_per_image: 4.0  # deg: visual angle spanned by the image's longer side (160 px: 40 px/deg)
rewards:
  stag_together: 5.0  # reward: B's payoff for reaching the stag with A there too
  stag_alone: -5.0  # reward: B's payoff for reaching the stag without A
  plant: 1.0  # reward: B's payoff for reaching a plant
move_cost: 0.1  # reward: paid by B for each of UP, DOWN, LEFT, RIGHT; STAND is free
partner_mix:  # agent A's policies and the probability of drawing each at reset; A's policy set (the intent head's classes, the observer's prior, the step tables' policy columns) is the policies at a number, 0 included; null: out of play
  stag: 0.8
  plant: 0.2
  switcher: null
  hesitant: null
  follower: null
  noisy: null
partners:
  switcher:
    hazard: 0.1  # 1/step: switcher: probability of switching to its other target before each of its moves after the first, until it has switched once (mean 1 / hazard steps to the switch)
    stag_first: 0.5  # switcher: probability that its first target is the stag (else the plant a forager heads for)
  hesitant:
    steps: 3  # steps: hesitant: the number of steps it STANDs at the start before it commits
    stag: 0.5  # hesitant: probability that it commits to the stag (else the plant a forager heads for)
  noisy:
    epsilon: 0.2  # noisy: probability that a move is uniform over the five moves instead of the stag hunter's
