"""Running a study's configs: the content-addressed run store (records, validation, quarantine, lock), the
executors (serial, self-healing process pool, dask), the sweep loop over missing records and the results
table read back from the store. Imports the study layer below it, never analysis, report or the CLI."""
