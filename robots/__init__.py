"""netguide.robots: robot state, motion models, mission executors and the robot process shell."""
