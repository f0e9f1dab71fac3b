"""MAVLink log replay of uavtrack run folders: playback to a ground station, decision replay
against the live decision log, and the trajectory plot rebuilt from the tlogs (``uavtrack``)."""
