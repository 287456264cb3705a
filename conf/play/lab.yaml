# Generated from cogmodel/settings.py (SessionConfig) by `python -m cogmodel.groups`:
# change a default, a range or a meaning there, not here.
# People playing B through B's eyes: the play app's server and sessions (cogmodel/play/).
host: 127.0.0.1  # address the server listens on and the Host it answers to; this machine's address on a lab network serves that network and needs play.token
port: 8765  # TCP port the server listens on (0: any free port, printed)
token: null  # experiment token every URL must carry (?token=...); null: none, loopback only
root: play  # directory of the sessions: <root>/<participant>/<session>/
consent: null  # HTML file of the information and consent screen; null: cogmodel/play/static/consent.html
practice: 2  # episodes: practice episodes before the recorded ones (never recorded)
episodes: 10  # episodes: recorded episodes per session
seed: 1000000000  # recorded episode j is played on the board seeded seed + j (the evaluate app's game j)
practice_seed: 2000000000  # practice episode j is played on the board seeded practice_seed + j
max_request_kb: 512  # KiB: largest request body the server reads (a step's pointer samples included)
max_sessions: 1000  # sessions: sessions one server process creates; one more is refused (429) until the server restarts
