"""The dashboard: state (core), web server (aiohttp), static page."""
