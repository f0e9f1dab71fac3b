"""The live map in a browser: the page (``static/``, package data) and what it is served from.

``mission_view`` builds the map the page draws, ``playback_feed`` a finished run's traffic;
the HTTP server is ``companion.adapters.view_server``. docs/live-view.md describes the page.
"""
