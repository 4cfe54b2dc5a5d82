"""Batched MuJoCo training environments (rsl-rl-lib VecEnv), one physics backend behind them."""
