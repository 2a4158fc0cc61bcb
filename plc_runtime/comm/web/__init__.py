"""The operator web HMI (WinCC's role): an aiohttp app in the comm process.

A thin adapter like the protocol servers: pages read the JSON API and the live stream, the
handlers read ``gateway.snapshot()`` and write through the write door; no plant logic here.
``server`` runs the app, ``api`` holds the JSON handlers, ``live`` the WebSocket stream,
``sessions`` the login sessions, ``static/`` the pages.
"""
