"""the closed loop and its two engines (Python and compiled), with its stages."""
