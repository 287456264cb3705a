# The game (SPEC section 1) and its display (SPEC section 2).
width: 5            # cells
height: 5           # cells
n_plants: 2
max_steps: 30       # T: the episode ends at the latest after this many steps (terminal, not a truncation)
cell_px: 32         # px per cell side; the state image is (cell_px*height) x (cell_px*width) x 3
deg_per_image: 4.0  # visual angle (degrees) spanned by the image's longer side; 160 px -> 40 px/deg
rewards:            # B's task payoffs
  stag_together: 5.0
  stag_alone: -5.0
  plant: 1.0
move_cost: 0.1      # paid by B for each of UP, DOWN, LEFT, RIGHT; STAND is free
partner_mix:        # agent A's policies and the probability of drawing each at reset
  stag: 0.8
  plant: 0.2
