"""The frozen pure-Python planner pieces the C core is tested against (issue 20: the differential oracle)."""
