"""netguide.runtime: Zenoh sessions and router, keys, codec and message schemas, transports,
clocks and deadlines, fault injection, metrics."""
