"""what a run means: metrics, expectations, claims over seeds, figures."""
