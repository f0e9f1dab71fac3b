"""The flight of one companion: take-off, tracking, failsafes, peers and the finish."""
