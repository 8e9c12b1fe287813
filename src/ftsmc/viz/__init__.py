"""Visualisation: matplotlib plots and meshcat replays."""
