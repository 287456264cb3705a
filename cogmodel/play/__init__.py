"""People play agent B's game through B's eyes, recorded in the evaluation's own tables.

The play app (``python -m cogmodel.play``) serves a page on which a person takes B's place: the
board is shown only as B's glimpse pyramid around the pointer (the pointer is the gaze), and one
key press is one game step of the engine, with A moving at the same time. Each session is a
directory ``<play.root>/<participant>/<session>/`` in the evaluation's schema
(:mod:`cogmodel.play.record`), so the fits and the analysis read people as they read agents.
"""
