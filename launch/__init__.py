"""netguide.launch: configs, roadmap and scenario generators and loaders, orchestrator,
monitor, run directory, reports and the ``netguide`` command line."""
