"""Plausibility checks of what an authenticated peer can still lie about.

Authentication says who spoke; these checkers say whether what was said can be true given what
this tracker knows. Each is pure (times passed in), bounded in memory per fleet member, and
counts every drop by reason in a ``Counter``:

* ``capture_claims.CaptureClaims``: peers' "caught"/"escaped" announcements;
* ``sightings.SightingGate``: relayed target sightings;
* ``obstacle_reports.ObstacleReports``: peers' obstacle cells (the pursuer then treats the kept
  ones as hearsay, ``companion.core.hearsay``);
* ``assignments``: virtual-target assignments (applied by ``companion.core.goal_selection``).

Envelope epochs, sequence numbers and stamps are judged once, at the bus
(``companion.protocol.peer_filter``), without comparing the two ends' clocks.
"""
