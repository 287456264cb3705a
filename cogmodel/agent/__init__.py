"""Agent B: its network (``model``) and the policy that plays it in the engine (``policy``)."""
