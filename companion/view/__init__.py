"""The live map in a browser: the page and the documents it reads.

The page is ``static/`` (package data, with the vendored MQTT.js browser bundle);
``mission_view`` builds the map it draws, ``playback_feed`` a finished run's traffic; the HTTP
server is ``companion.adapters.view_server``. ``companion --mock``'s ``--view``/``--gcs`` flags
are ``companion.view_options`` and the companion's progress line is
``companion.terminal_progress``. docs/live-view.md describes them.
"""
