"""netguide.nodes: the sensor node (roadmap types, partition, local neighbourhoods, candidate
paths, payoffs, max-plus, safety) and its process shell."""
