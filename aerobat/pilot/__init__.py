"""The synthetic expert pilot (world side): intended trajectories, demonstrations, corpora.

Only the pilot, the experiments and evaluation code may read an intended
trajectory: it is the ground truth of what the expert meant to fly.
"""
