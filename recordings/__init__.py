"""Capture and presentation: MCAP recording, recovery, replay, and the Rerun viewer."""
