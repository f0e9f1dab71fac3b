"""The live map in a browser, and the terminal progress line.

The page is ``static/`` (package data, with the vendored MQTT.js browser bundle);
``mission_view`` builds the map it draws, ``playback_feed`` a finished run's traffic; the HTTP
server is ``companion.adapters.view_server``. ``mock_options`` holds ``companion --mock``'s
``--view``/``--gcs`` flags and starts the server as a child; ``terminal`` prints the companion's
progress line. docs/live-view.md describes them.
"""
