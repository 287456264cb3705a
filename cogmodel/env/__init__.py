"""The Stag Hunt: rules engine (engine), board helpers and the Gymnasium faces (gym_api)."""
