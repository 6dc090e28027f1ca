"""Physics and physiology of the simulated user and the exoskeleton: no Gymnasium, no torch."""
