"""Teachers without a real student: the simulated student and its noise CMDP."""
