"""Fourier Latent Dynamics (Li et al. 2024) as configured in the paper's FLD tables."""
