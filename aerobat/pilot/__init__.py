"""The synthetic expert pilot (world side): intended trajectories, demonstrations, corpora.

Only the pilot, the experiments and evaluation code may read an intended
trajectory: it is the ground truth of what the expert meant to fly.
"""

DEFAULT_WIND_MPS = (1.0, 0.5, 0.0)
"""Default demonstration weather's steady wind, m/s world NED (a 1.1 m/s breeze);
:data:`aerobat.pilot.demonstrate.DEFAULT_WIND` is built from these, kept here so that
the CLI's parser can show them without importing the world."""
DEFAULT_TURBULENCE = 0.3
"""Its Dryden turbulence sigma, m/s rms."""
DEFAULT_WIND_ALTITUDE_M = 25.0
"""Its reference altitude, m."""
