"""netguide.patrol: pure patrol algorithms (area patrol by spanning trees, fence patrol by FOP)."""
