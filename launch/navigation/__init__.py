"""The navigation run: the in-process engine and ``simulate_navigation``, the multi-process
``Deployment``, its monitor and the run-directory outputs. The navigate mission runs it, and
so does the area patrol for its transit to the patrol cycle (docs/area-patrol.md)."""
