"""Frequency-based Overlapping Patrol (fence patrol) with a realistic motion model.

Pure algorithms (no I/O), after seed 001 and ``docs/fence-patrol.md``:

- :mod:`.model`: the fence (one speed or per-stretch speeds), ``T(x) = x / v + d(x)``, FOP
  parameters;
- :mod:`.closed_form`: the seed's Eq. 1-6 and §3.3.2 worst interval;
- :mod:`.simulate`: the exact event-driven FOP simulation (the ground truth);
- :mod:`.validate`: an independent check that robots never overlap;
- :mod:`.evaluate`: point series and fence-wide figures from either model;
- :mod:`.optimize`: the best overlap per criterion and the inverse questions;
- :mod:`.experiment`: the seed's experiment with noisy runs (Figures 5-6);
- :mod:`.svg`: the visit-interval plot, rendered to a string.
"""
