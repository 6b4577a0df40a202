"""From a results table and a study to answers: Kriging surfaces (surrogate), the multi-objective filter,
optimum and Pareto (select), the study analysis and its tables, saved surfaces and predict. Imports the
study layer, never runs (no executor, no store), report or the CLI."""
