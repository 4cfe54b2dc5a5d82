"""Network definitions (one module each) that are not rsl-rl-lib's own."""
