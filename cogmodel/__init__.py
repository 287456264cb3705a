"""cogmodel: computational-rationality models of human eye movements in multi-agent tasks."""
