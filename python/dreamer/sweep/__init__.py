"""`python -m dreamer.sweep`: agents x seeds x tracks x scenarios x train-flag axes, trained and
evaluated in parallel on Ray, then aggregated over seeds (python/dreamer/README.md).

One module per job: `grid` (the grid and its trials), `commands` (each trial's command lines),
`store` (DIR/sweep.json), `tasks` (the Ray tasks' bodies), `progress` (the live table),
`cluster` (Ray and the run), `aggregate` (merged evaluation, tables, curves), `cli`.
"""
