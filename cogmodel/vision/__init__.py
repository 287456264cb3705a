"""Agent B's eyes: where gaze lands and what it costs (gaze), what it sees there (glimpse)."""
