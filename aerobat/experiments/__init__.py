"""§6 experiments: autonomous flight, the hand-coded baseline, model improvement, reports.

World side and learning side meet here: experiments fly the learning side's controller
on the world (:mod:`aerobat.sim`) and judge it against the pilot's ground truth
(:mod:`aerobat.pilot`). See docs/experiments.md.
"""
