"""`python -m dreamer.analyze`: the seed paper's reconstruction table, latent map and learning
curves, from trained runs (python/dreamer/README.md).

One module per subcommand: `reconstruction`, `latent_map`, `curves`, `recon_grid`; what they
share: `inputs` (arguments, tracks, the LiDAR's geometry), `turns` and `points` (where on the
track), `lap` (one traced lap), `figures`; and `cli`.
"""
