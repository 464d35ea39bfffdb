"""Command-line tools around the graph: launcher, recorder, bag and topic tools."""
